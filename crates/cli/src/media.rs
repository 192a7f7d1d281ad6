//! Writing images and animations for people to look at.

use std::path::Path;

use anyhow::{Context, Result};
use image::{codecs::gif, Delay, Frame, RgbImage, RgbaImage};
use s2v_envs::Pixels;

/// The newest frame of a pixel observation as one RGB image, cameras side by side.
pub fn to_image(p: &Pixels, cameras: usize) -> RgbImage {
    let plane = p.width * p.height;
    let groups = p.rgb_channels() / 3;
    let cameras = cameras.clamp(1, groups.max(1));
    let first = groups - cameras;
    let mut img = RgbImage::new((p.width * cameras) as u32, p.height as u32);
    for c in 0..cameras {
        let base = (first + c) * 3 * plane;
        for y in 0..p.height {
            for x in 0..p.width {
                let i = y * p.width + x;
                let px = [
                    p.rgb[base + i],
                    p.rgb[base + plane + i],
                    p.rgb[base + 2 * plane + i],
                ];
                img.put_pixel((c * p.width + x) as u32, y as u32, image::Rgb(px));
            }
        }
    }
    img
}

/// Writes `bytes` to `path` through a temporary file and a rename (one implementation, in
/// s2v-learn, shared with checkpoints).
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<()> {
    s2v_learn::fsutil::atomic_write(path, bytes)
        .with_context(|| format!("writing {}", path.display()))
}

pub fn write_png(path: &Path, img: &RgbImage) -> Result<()> {
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )?;
    atomic_write(path, &bytes)
}

/// An animated GIF, looping, `delay_ms` per frame.
pub fn write_gif(path: &Path, frames: &[RgbImage], delay_ms: u32) -> Result<()> {
    let mut bytes = Vec::new();
    {
        let mut encoder = gif::GifEncoder::new_with_speed(&mut bytes, 10);
        encoder.set_repeat(gif::Repeat::Infinite)?;
        for f in frames {
            let rgba: RgbaImage = image::DynamicImage::ImageRgb8(f.clone()).to_rgba8();
            encoder.encode_frame(Frame::from_parts(
                rgba,
                0,
                0,
                Delay::from_numer_denom_ms(delay_ms, 1),
            ))?;
        }
    }
    atomic_write(path, &bytes)
}

/// Up to `count` evenly spaced frames side by side.
pub fn write_strip(path: &Path, frames: &[RgbImage], count: usize) -> Result<()> {
    anyhow::ensure!(!frames.is_empty(), "no frames to write");
    let count = count.clamp(1, frames.len());
    let (w, h) = frames[0].dimensions();
    let mut strip = RgbImage::new(w * count as u32, h);
    for k in 0..count {
        let idx = if count == 1 {
            0
        } else {
            k * (frames.len() - 1) / (count - 1)
        };
        image::imageops::replace(&mut strip, &frames[idx], (k as u32 * w) as i64, 0);
    }
    write_png(path, &strip)
}

/// The `ffmpeg` executable on PATH, if any: MP4 needs an H.264 encoder, and the registries'
/// pure-Rust crates have none, so s2v pipes raw frames into the system's ffmpeg.
pub fn ffmpeg() -> Option<std::path::PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join("ffmpeg"))
        .find(|p| p.is_file())
}

/// An H.264 MP4 at `fps` frames per second (odd sizes padded to even, as yuv420p needs),
/// written to a temporary name and renamed, so a failed encode leaves no partial file.
pub fn write_mp4(path: &Path, frames: &[RgbImage], fps: f64) -> Result<()> {
    use std::io::Write as _;
    use std::process::{Command, Stdio};
    anyhow::ensure!(!frames.is_empty(), "no frames to write");
    let ffmpeg = ffmpeg().context("MP4 needs ffmpeg on PATH (apt install ffmpeg)")?;
    let (w, h) = frames[0].dimensions();
    let tmp = path.with_extension("mp4.part");
    let mut child = Command::new(&ffmpeg)
        .args([
            "-loglevel",
            "error",
            "-y",
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgb24",
        ])
        .args([
            "-s",
            &format!("{w}x{h}"),
            "-r",
            &format!("{fps}"),
            "-i",
            "-",
        ])
        .args([
            "-vf",
            "pad=ceil(iw/2)*2:ceil(ih/2)*2",
            "-pix_fmt",
            "yuv420p",
        ])
        .args(["-c:v", "libx264", "-f", "mp4"])
        .arg(&tmp)
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| format!("starting {}", ffmpeg.display()))?;
    {
        let mut stdin = child.stdin.take().context("ffmpeg's stdin")?;
        for f in frames {
            stdin
                .write_all(f.as_raw())
                .context("piping frames to ffmpeg")?;
        }
    }
    let out = child.wait_with_output().context("waiting for ffmpeg")?;
    if !out.status.success() {
        let _ = std::fs::remove_file(&tmp);
        anyhow::bail!(
            "ffmpeg failed to encode {}: {}",
            path.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))
}
