//! Scripted success rate: `--example maniskill_scripted -- ID N [seed]` (prints failures).
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let id = args
        .get(1)
        .map(String::as_str)
        .unwrap_or("maniskill/pick-cube-v0");
    let n: usize = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(10);
    let seed: u64 = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(0);
    let t = std::time::Instant::now();
    let r = s2v_envs::maniskill::scripted::run_scripted(id, n, seed)?;
    println!(
        "{r:?} rate {:.2} in {:.1}s",
        r.success_rate(),
        t.elapsed().as_secs_f64()
    );
    Ok(())
}
