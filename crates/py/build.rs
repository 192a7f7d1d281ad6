//! The extension is loaded by Python from wherever the wheel is installed. It links libtorch
//! (through the CLI) and MuJoCo, and finds them at run time in the `torch` and `mujoco` wheels
//! installed beside it: `site-packages/s2v/_native*.so` has the RUNPATH
//! `$ORIGIN/../torch/lib:$ORIGIN/../mujoco`. A wheel for this checkout only (tools/test_python.sh)
//! also gets the checkout's `.deps` as a fallback; the relocatable wheel (`make check-wheel`,
//! `S2V_WHEEL_RELOCATABLE=1`) does not, so it never reads a checkout.
fn main() {
    println!("cargo:rerun-if-env-changed=S2V_WHEEL_RELOCATABLE");
    let relocatable = match std::env::var("S2V_WHEEL_RELOCATABLE").as_deref() {
        Ok("1") => true,
        Ok("0") | Err(_) => false,
        Ok(other) => panic!("S2V_WHEEL_RELOCATABLE={other}: use 1 (relocatable wheel) or 0"),
    };
    // Site-packages first, so that in a venv with the `torch` wheel the extension shares the
    // libtorch that `import torch` loads.
    println!("cargo:rustc-link-arg-cdylib=-Wl,-rpath,$ORIGIN/../torch/lib");
    println!("cargo:rustc-link-arg-cdylib=-Wl,-rpath,$ORIGIN/../mujoco");
    if relocatable {
        // Link time only: the libraries to link against come from the checkout's .deps.
        let mujoco = s2v_build::mujoco_lib_dir();
        println!("cargo:rustc-link-search=native={}", mujoco.display());
    } else {
        s2v_build::link_runtime_libraries(true);
    }
}
