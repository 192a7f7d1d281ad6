fn main() {
    // Fails with a message naming `make setup` when MuJoCo is missing.
    s2v_build::link_runtime_libraries(false);
    println!(
        "cargo:rustc-env=S2V_DEFAULT_DEPS_DIR={}",
        s2v_build::deps_dir().canonicalize().unwrap().display()
    );
}
