//! Prior maps in the ROS `map_server` format: a YAML file naming a PGM image.
//!
//! ```yaml
//! image: test3_indoor.pgm      # relative to this file
//! resolution: 0.05             # m/pixel
//! origin: [-1.0, -6.0, 0.0]    # lower-left pixel's corner in the map frame: x, y, yaw
//! negate: 0                    # 0: white free, black occupied; 1: the reverse
//! occupied_thresh: 0.65
//! free_thresh: 0.196
//! mode: trinary                # trinary (default), scale or raw
//! ```
//!
//! The conversion is map_server's: with `negate: 0` a pixel of value `v` (of `maxval`) has
//! occupancy probability `p = (maxval - v) / maxval`; `p > occupied_thresh` is occupied (100),
//! `p < free_thresh` free (0), anything between unknown (-1) in `trinary` mode or scaled to
//! 1..99 in `scale` mode; `raw` takes the pixel value itself (values over 100 are unknown).
//! The image's top row is the map's highest `y` (grid row 0 is the lowest `y`).

use std::path::{Path, PathBuf};

use glam::DVec2;
use serde::Deserialize;
use swan_common::GridMap;
use swan_common::grid::occupancy;

/// Why a map could not be loaded. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    #[error("cannot read map file {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("map file {path}: {message}")]
    Yaml { path: PathBuf, message: String },
    #[error("map file {path}: `{key}` = {value}: {expected}")]
    Invalid {
        path: PathBuf,
        key: &'static str,
        value: String,
        expected: &'static str,
    },
    #[error("map image {path}: {message}")]
    Image { path: PathBuf, message: String },
}

/// How pixel values become occupancy, as map_server's `mode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    #[default]
    Trinary,
    Scale,
    Raw,
}

/// `negate` is written `0`/`1` by map_saver and `true`/`false` by some hand-made files.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(untagged)]
enum Negate {
    Int(i64),
    Bool(bool),
}

/// The YAML file's keys (map_server's names).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct MapYaml {
    image: String,
    resolution: f64,
    origin: Vec<f64>,
    #[serde(default = "default_negate")]
    negate: Negate,
    #[serde(default = "default_occupied")]
    occupied_thresh: f64,
    #[serde(default = "default_free")]
    free_thresh: f64,
    #[serde(default)]
    mode: Mode,
}

fn default_negate() -> Negate {
    Negate::Int(0)
}
fn default_occupied() -> f64 {
    0.65
}
fn default_free() -> f64 {
    0.196
}

/// A decoded greyscale image: `width * height` values, top row first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GreyImage {
    pub width: usize,
    pub height: usize,
    pub maxval: u16,
    pub pixels: Vec<u16>,
}

/// Largest image accepted (a 50 km^2 map at 5 cm is far below this), so a corrupt header
/// cannot ask for terabytes.
pub const MAX_PIXELS: usize = 400_000_000;

/// Reads a PGM image, binary (`P5`, 8 or 16 bit) or plain (`P2`).
pub fn read_pgm(bytes: &[u8]) -> Result<GreyImage, String> {
    let mut pos = 0usize;
    let magic = token(bytes, &mut pos).ok_or("empty file, expected a PGM header")?;
    let binary = match magic {
        b"P5" => true,
        b"P2" => false,
        other => {
            return Err(format!(
                "not a PGM image: magic `{}`, expected P5 or P2",
                String::from_utf8_lossy(&other[..other.len().min(8)])
            ));
        }
    };
    let mut header = [0usize; 3];
    for (slot, name) in header.iter_mut().zip(["width", "height", "maxval"]) {
        let t = token(bytes, &mut pos).ok_or_else(|| format!("header ends before {name}"))?;
        *slot = std::str::from_utf8(t)
            .ok()
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| {
                format!(
                    "header {name} `{}` is not a number",
                    String::from_utf8_lossy(t)
                )
            })?;
    }
    let [width, height, maxval] = header;
    if width == 0 || height == 0 {
        return Err(format!("image is {width} x {height} pixels"));
    }
    if width.saturating_mul(height) > MAX_PIXELS {
        return Err(format!(
            "image is {width} x {height} pixels, more than the {MAX_PIXELS} accepted"
        ));
    }
    if !(1..=65535).contains(&maxval) {
        return Err(format!("maxval {maxval} outside 1..=65535"));
    }
    let n = width * height;
    let mut pixels = Vec::with_capacity(n);
    if binary {
        // Exactly one whitespace byte after maxval, then the raster.
        pos += 1;
        let bpp = if maxval > 255 { 2 } else { 1 };
        let raster = bytes.get(pos..).unwrap_or_default();
        if raster.len() < n * bpp {
            return Err(format!(
                "raster truncated: {} bytes for {width} x {height} pixels of {bpp} byte(s)",
                raster.len()
            ));
        }
        if bpp == 1 {
            pixels.extend(raster[..n].iter().map(|&b| u16::from(b)));
        } else {
            pixels.extend(
                raster[..2 * n]
                    .chunks_exact(2)
                    .map(|c| u16::from_be_bytes([c[0], c[1]])),
            );
        }
    } else {
        for i in 0..n {
            let t = token(bytes, &mut pos)
                .ok_or_else(|| format!("raster truncated: {i} of {n} pixel values"))?;
            let v: u32 = std::str::from_utf8(t)
                .ok()
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| {
                    format!(
                        "pixel {i}: `{}` is not a number",
                        String::from_utf8_lossy(t)
                    )
                })?;
            pixels.push(v.min(u32::from(u16::MAX)) as u16);
        }
    }
    if let Some(i) = pixels.iter().position(|&v| usize::from(v) > maxval) {
        return Err(format!(
            "pixel {i} value {} exceeds maxval {maxval}",
            pixels[i]
        ));
    }
    Ok(GreyImage {
        width,
        height,
        maxval: maxval as u16,
        pixels,
    })
}

/// The next whitespace-separated header token, skipping `#` comments.
fn token<'a>(bytes: &'a [u8], pos: &mut usize) -> Option<&'a [u8]> {
    loop {
        while *pos < bytes.len() && bytes[*pos].is_ascii_whitespace() {
            *pos += 1;
        }
        if *pos < bytes.len() && bytes[*pos] == b'#' {
            while *pos < bytes.len() && bytes[*pos] != b'\n' {
                *pos += 1;
            }
            continue;
        }
        break;
    }
    let start = *pos;
    while *pos < bytes.len() && !bytes[*pos].is_ascii_whitespace() {
        *pos += 1;
    }
    (*pos > start).then(|| &bytes[start..*pos])
}

/// Writes an 8-bit binary PGM (`P5`), top row first.
pub fn write_pgm(image: &GreyImage) -> Vec<u8> {
    let mut out = format!(
        "P5\n{} {}\n{}\n",
        image.width,
        image.height,
        image.maxval.min(255)
    )
    .into_bytes();
    out.extend(image.pixels.iter().map(|&v| v.min(255) as u8));
    out
}

/// Loads a map_server YAML file and its image into an occupancy grid in `frame_id`.
pub fn load_map(yaml_path: &Path, frame_id: &str) -> Result<GridMap<i8>, MapError> {
    let text = std::fs::read_to_string(yaml_path).map_err(|source| MapError::Io {
        path: yaml_path.to_owned(),
        source,
    })?;
    let spec: MapYaml = serde_yaml_ng::from_str(&text).map_err(|e| MapError::Yaml {
        path: yaml_path.to_owned(),
        message: e.to_string(),
    })?;
    let invalid = |key, value: String, expected| MapError::Invalid {
        path: yaml_path.to_owned(),
        key,
        value,
        expected,
    };
    if !(spec.resolution.is_finite() && spec.resolution > 0.0) {
        return Err(invalid(
            "resolution",
            spec.resolution.to_string(),
            "a finite value > 0, m/pixel",
        ));
    }
    if spec.origin.len() != 3 || spec.origin.iter().any(|v| !v.is_finite()) {
        return Err(invalid(
            "origin",
            format!("{:?}", spec.origin),
            "[x, y, yaw] with finite values",
        ));
    }
    if spec.origin[2].abs() > 1e-9 {
        return Err(invalid(
            "origin",
            format!("{:?}", spec.origin),
            "a yaw of 0 (rotated maps are not supported; rotate the image instead)",
        ));
    }
    let negate = match spec.negate {
        Negate::Int(0) | Negate::Bool(false) => false,
        Negate::Int(1) | Negate::Bool(true) => true,
        Negate::Int(other) => return Err(invalid("negate", other.to_string(), "0 or 1")),
    };
    for (key, v) in [
        ("occupied_thresh", spec.occupied_thresh),
        ("free_thresh", spec.free_thresh),
    ] {
        if !(0.0..=1.0).contains(&v) {
            return Err(invalid(key, v.to_string(), "a probability in [0, 1]"));
        }
    }
    if spec.free_thresh >= spec.occupied_thresh {
        return Err(invalid(
            "free_thresh",
            spec.free_thresh.to_string(),
            "less than occupied_thresh",
        ));
    }
    if spec.image.is_empty() {
        return Err(invalid("image", "\"\"".into(), "the image file's path"));
    }
    let image_path = yaml_path
        .parent()
        .unwrap_or_else(|| Path::new("."))
        .join(&spec.image);
    let bytes = std::fs::read(&image_path).map_err(|source| MapError::Io {
        path: image_path.clone(),
        source,
    })?;
    let image = read_pgm(&bytes).map_err(|message| MapError::Image {
        path: image_path.clone(),
        message,
    })?;
    let mut grid = GridMap::new(
        frame_id,
        DVec2::new(spec.origin[0], spec.origin[1]),
        spec.resolution,
        image.width,
        image.height,
        occupancy::UNKNOWN,
    );
    let maxval = f64::from(image.maxval);
    for row in 0..image.height {
        let iy = image.height - 1 - row;
        for ix in 0..image.width {
            let v = image.pixels[row * image.width + ix];
            let value = if spec.mode == Mode::Raw {
                if v <= 100 {
                    v as i8
                } else {
                    occupancy::UNKNOWN
                }
            } else {
                let p = if negate {
                    f64::from(v) / maxval
                } else {
                    (maxval - f64::from(v)) / maxval
                };
                if p > spec.occupied_thresh {
                    occupancy::OCCUPIED
                } else if p < spec.free_thresh {
                    occupancy::FREE
                } else if spec.mode == Mode::Scale {
                    let s =
                        99.0 * (p - spec.free_thresh) / (spec.occupied_thresh - spec.free_thresh);
                    s.round().clamp(1.0, 99.0) as i8
                } else {
                    occupancy::UNKNOWN
                }
            };
            let i = grid.index(ix, iy);
            grid.data[i] = value;
        }
    }
    Ok(grid)
}

/// The image and YAML text that [`load_map`] reads back as `grid` (trinary, 0 free, 100
/// occupied, -1 unknown; written as map_saver does: 254 free, 0 occupied, 205 unknown).
pub fn to_map_server(grid: &GridMap<i8>, image_file_name: &str) -> (GreyImage, String) {
    let mut pixels = Vec::with_capacity(grid.width * grid.height);
    for row in 0..grid.height {
        let iy = grid.height - 1 - row;
        for ix in 0..grid.width {
            pixels.push(match grid.data[grid.index(ix, iy)] {
                v if v < 0 => 205,
                v if v >= 65 => 0,
                v if v <= 19 => 254,
                _ => 205,
            });
        }
    }
    let yaml = format!(
        "image: {image_file_name}\nmode: trinary\nresolution: {}\norigin: [{}, {}, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
        grid.resolution_m, grid.origin_m.x, grid.origin_m.y
    );
    (
        GreyImage {
            width: grid.width,
            height: grid.height,
            maxval: 255,
            pixels,
        },
        yaml,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp_dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("swan-route-map-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&d).expect("temp dir");
        d
    }

    #[test]
    fn p2_with_comments_and_p5_read_the_same() {
        let p2 = b"P2\n# a comment\n3 2\n255\n0 128 255\n255 # mid\n 0 10\n";
        let a = read_pgm(p2).expect("p2");
        let mut p5 = b"P5 3 2 255\n".to_vec();
        p5.extend([0, 128, 255, 255, 0, 10]);
        let b = read_pgm(&p5).expect("p5");
        assert_eq!(a, b);
        assert_eq!(a.pixels, vec![0, 128, 255, 255, 0, 10]);
    }

    #[test]
    fn sixteen_bit_p5() {
        let mut p5 = b"P5 2 1 65535\n".to_vec();
        p5.extend([0xff, 0xff, 0x00, 0x01]);
        let img = read_pgm(&p5).expect("p5 16");
        assert_eq!(img.pixels, vec![65535, 1]);
    }

    #[test]
    fn malformed_images_are_errors_not_panics() {
        for bad in [
            &b""[..],
            b"P6 1 1 255\n\0\0\0",
            b"P5 2 2 255\n\0",
            b"P5 0 3 255\n",
            b"P5 99999999 99999999 255\n",
            b"P2 2 1 255\n1",
            b"P2 1 1 10\n11",
            b"P5 x 1 255\n",
            b"P5 1 1 70000\n\0",
        ] {
            assert!(read_pgm(bad).is_err(), "{:?}", String::from_utf8_lossy(bad));
        }
    }

    #[test]
    fn round_trip_through_files_keeps_cells_and_flips_rows() {
        let mut g = GridMap::new("map", DVec2::new(-1.0, 2.0), 0.1, 4, 3, occupancy::FREE);
        *g.get_mut(0, 0).expect("cell") = occupancy::OCCUPIED; // lowest y, first column
        *g.get_mut(3, 2).expect("cell") = occupancy::UNKNOWN;
        let (img, yaml) = to_map_server(&g, "m.pgm");
        // Row 0 of the image is the top: the occupied cell is in the last image row.
        assert_eq!(img.pixels[2 * 4], 0);
        let d = tmp_dir("rt");
        std::fs::write(d.join("m.pgm"), write_pgm(&img)).expect("write");
        std::fs::write(d.join("m.yaml"), yaml).expect("write");
        let back = load_map(&d.join("m.yaml"), "map").expect("load");
        assert_eq!(back, g);
    }

    #[test]
    fn negate_and_scale_follow_map_server() {
        let d = tmp_dir("modes");
        std::fs::write(d.join("a.pgm"), b"P2 3 1 255\n0 128 255\n").expect("write");
        std::fs::write(
            d.join("a.yaml"),
            "image: a.pgm\nresolution: 1\norigin: [0, 0, 0]\nnegate: 1\n",
        )
        .expect("write");
        let g = load_map(&d.join("a.yaml"), "map").expect("load");
        assert_eq!(g.data, vec![0, -1, 100]);
        std::fs::write(
            d.join("b.yaml"),
            "image: a.pgm\nresolution: 1\norigin: [0, 0, 0]\nnegate: 0\nmode: scale\n",
        )
        .expect("write");
        let g = load_map(&d.join("b.yaml"), "map").expect("load");
        assert_eq!(g.data[0], 100);
        assert_eq!(g.data[2], 0);
        assert!((1..=99).contains(&g.data[1]), "{}", g.data[1]);
    }

    #[test]
    fn bad_yaml_names_file_and_key() {
        let d = tmp_dir("bad");
        std::fs::write(d.join("ok.pgm"), b"P2 1 1 255\n255\n").expect("write");
        for (text, needle) in [
            (
                "image: ok.pgm\nresolution: -1\norigin: [0,0,0]\n",
                "resolution",
            ),
            ("image: ok.pgm\nresolution: 1\norigin: [0,0]\n", "origin"),
            (
                "image: ok.pgm\nresolution: 1\norigin: [0,0,0.5]\n",
                "yaw of 0",
            ),
            (
                "image: ok.pgm\nresolution: 1\norigin: [0,0,0]\nnegate: 3\n",
                "negate",
            ),
            (
                "image: ok.pgm\nresolution: 1\norigin: [0,0,0]\nfree_thresh: 0.9\n",
                "free_thresh",
            ),
            (
                "image: missing.pgm\nresolution: 1\norigin: [0,0,0]\n",
                "missing.pgm",
            ),
            (
                "image: ok.pgm\nresolution: 1\norigin: [0,0,0]\ncolour: red\n",
                "colour",
            ),
            (
                "image: ok.pgm\nresolution: 1\norigin: [0,0,0]\nmode: fancy\n",
                "fancy",
            ),
            (": : :\n", "bad.yaml"),
        ] {
            let p = d.join("bad.yaml");
            std::fs::write(&p, text).expect("write");
            let e = load_map(&p, "map").expect_err(text).to_string();
            assert!(e.contains(needle), "{e} lacks {needle}");
            assert!(e.contains("bad.yaml") || e.contains("missing.pgm"), "{e}");
        }
        let e = load_map(&d.join("nope.yaml"), "map")
            .expect_err("missing")
            .to_string();
        assert!(e.contains("nope.yaml"), "{e}");
    }
}
