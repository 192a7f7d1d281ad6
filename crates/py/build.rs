// The extension is loaded by Python from wherever the wheel is installed, so it carries an
// rpath to the project-local MuJoCo in .deps (as the s2v binaries do).
fn main() {
    s2v_build::link_runtime_libraries(false);
}
