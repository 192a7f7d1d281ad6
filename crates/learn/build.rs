fn main() {
    s2v_build::link_runtime_libraries(true);
}
