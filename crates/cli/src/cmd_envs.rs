use std::io::Write;

use anyhow::Result;

#[derive(clap::Args)]
pub struct Args {
    /// Print the full specs as JSON lines instead of a table.
    #[arg(long)]
    json: bool,
}

/// Writes through a fallible handle, so a closed pipe (`s2v envs | head`) is an error that
/// `main` turns into a quiet exit, not a panic.
pub fn run(args: Args) -> Result<()> {
    let mut out = std::io::stdout().lock();
    if !args.json {
        writeln!(
            out,
            "{:<30} {:>5} {:>6} {:>7} {:>9}  {:<22} {:>7}  description",
            "task", "state", "action", "ep_len", "dt_s", "pixels (default)", "success"
        )?;
    }
    for entry in s2v_envs::registry() {
        let env = s2v_envs::make(entry.id)?;
        let spec = env.spec();
        if args.json {
            let line = serde_json::json!({"id": entry.id, "aliases": entry.aliases, "spec": spec});
            writeln!(out, "{line}")?;
            continue;
        }
        let img = &spec.default_image;
        let pixels = format!(
            "{}x{} {}{} cam {}",
            img.width,
            img.height,
            if img.depth { "RGBD" } else { "RGB" },
            if img.frame_stack > 1 {
                format!(" x{}", img.frame_stack)
            } else {
                String::new()
            },
            img.cameras.join("+")
        );
        let aliases = if entry.aliases.is_empty() {
            String::new()
        } else {
            format!(" (alias {})", entry.aliases.join(", "))
        };
        writeln!(
            out,
            "{:<30} {:>5} {:>6} {:>7} {:>9.4}  {:<22} {:>7}  {}{aliases}",
            entry.id,
            spec.state_dim,
            spec.action_dim,
            spec.episode_len,
            spec.control_timestep,
            pixels,
            if spec.reports_success { "yes" } else { "no" },
            spec.description
        )?;
    }
    Ok(())
}
