use anyhow::Result;

#[derive(clap::Args)]
pub struct Args {
    /// Print the full specs as JSON lines instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> Result<()> {
    if !args.json {
        println!(
            "{:<30} {:>5} {:>6} {:>7} {:>9}  {:<22} {:>7}  description",
            "task", "state", "action", "ep_len", "dt_s", "pixels (default)", "success"
        );
    }
    for entry in s2v_envs::registry() {
        let env = (entry.build)(None)?;
        let spec = env.spec();
        if args.json {
            println!("{}", serde_json::json!({"id": entry.id, "spec": spec}));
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
        println!(
            "{:<30} {:>5} {:>6} {:>7} {:>9.4}  {:<22} {:>7}  {}",
            entry.id,
            spec.state_dim,
            spec.action_dim,
            spec.episode_len,
            spec.control_timestep,
            pixels,
            if spec.reports_success { "yes" } else { "no" },
            spec.description
        );
    }
    Ok(())
}
