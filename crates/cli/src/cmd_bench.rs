use anyhow::Result;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(clap::Subcommand)]
enum What {
    /// Physics, env stepping, rendering and vectorised throughput.
    Env(EnvArgs),
}

#[derive(clap::Args)]
pub struct EnvArgs {
    #[arg(long, default_value = "dmc/cartpole-swingup")]
    task: String,
    /// Agent steps per measurement.
    #[arg(long, default_value_t = 20000)]
    steps: usize,
}

pub fn run(args: Args) -> Result<()> {
    match args.what {
        What::Env(a) => bench_env(a),
    }
}

fn bench_env(_args: EnvArgs) -> Result<()> {
    anyhow::bail!("not yet implemented")
}
