fn main(){ println!("{}", s2v_sim::mujoco_version()); }
