//! Prints the Panda's rest TCP pose and camera poses, and writes camera images to a folder.
//! `cargo run -p s2v-envs --release --example maniskill_cameras -- maniskill/pick-cube-v0 /tmp/ms`

use s2v_envs::{make_with, Env, EnvOptions, PixelConfig};
use s2v_sim::VisualPreset;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let id = args
        .get(1)
        .map(String::as_str)
        .unwrap_or("maniskill/pick-cube-v0");
    let out = std::path::PathBuf::from(args.get(2).map(String::as_str).unwrap_or("/tmp/ms"));
    let size: usize = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(64);
    std::fs::create_dir_all(&out)?;
    let mut env = make_with(
        id,
        &EnvOptions {
            pixels: Some(PixelConfig {
                width: size,
                height: size,
                cameras: vec![],
                depth: true,
                preset: VisualPreset::Reference,
            }),
            ..Default::default()
        },
    )?;
    let ts = env.reset(0)?;
    println!("state ({}): {:?}", ts.obs.state.len(), ts.obs.state);
    let data = env.physics().unwrap();
    let model = data.model();
    for c in 0..model.ncam() {
        println!(
            "camera {} at {:?} xmat {:?}",
            model.name_of(s2v_sim::ObjKind::Camera, c),
            &data.cam_xpos()[3 * c..3 * c + 3],
            &data.cam_xmat()[9 * c..9 * c + 9]
        );
    }
    let px = ts.obs.pixels.unwrap();
    let plane = px.width * px.height;
    for c in 0..px.rgb_channels() / 3 {
        let mut img = image::RgbImage::new(px.width as u32, px.height as u32);
        for i in 0..plane {
            let rgb = [0, 1, 2].map(|k| px.rgb[(3 * c + k) * plane + i]);
            img.put_pixel(
                (i % px.width) as u32,
                (i / px.width) as u32,
                image::Rgb(rgb),
            );
        }
        img.save(out.join(format!("cam{c}_rgb.png")))?;
        let depth = &px.depth_m[c * plane..(c + 1) * plane];
        let (lo, hi) = depth.iter().fold((f32::MAX, f32::MIN), |(a, b), &d| {
            (a.min(d), b.max(d.min(3.0)))
        });
        println!(
            "camera {c}: depth {lo:.3}..{hi:.3} m, centre {:.3}",
            depth[plane / 2 + px.width / 2]
        );
        let mut dimg = image::GrayImage::new(px.width as u32, px.height as u32);
        for (i, d) in depth.iter().enumerate() {
            let v = ((d.min(hi) - lo) / (hi - lo).max(1e-6) * 255.0) as u8;
            dimg.put_pixel(
                (i % px.width) as u32,
                (i / px.width) as u32,
                image::Luma([v]),
            );
        }
        dimg.save(out.join(format!("cam{c}_depth.png")))?;
    }
    Ok(())
}
