//! The `s2v` binary: the CLI of src/lib.rs behind the OpenMP re-exec, which only a program
//! that owns its process may do (the Python console script does its own, in Python).

fn main() -> std::process::ExitCode {
    s2v_learn::runtime::ensure_passive_omp();
    std::process::ExitCode::from(s2v_cli::run_main(std::env::args_os()))
}
