//! The telepresence camera: a first-person picture rendered from the same ray casts as the
//! sensors. Each image column casts one ray and collects everything it passes; each pixel of
//! the column looks up or down by its elevation, and shows the first thing whose height band
//! it meets there (walls, furniture parts, people, robots, obstacles — each its own colour,
//! darker with distance, lighter with height), or the floor (tiled, so motion shows) or the
//! ceiling. Encoded as PNG or JPEG.

use rapier2d::math::Vector;
use rapier2d::prelude::{QueryFilter, QueryPipeline, Ray, RigidBodyHandle};

use crate::tag::{Kind, Tag};

/// Where the camera is and what it frames.
#[derive(Debug, Clone, Copy)]
pub struct View {
    pub x: f64,
    pub y: f64,
    pub z_m: f64,
    /// Direction of the image centre (robot heading + pan), radians.
    pub yaw: f64,
    /// Up is positive, radians.
    pub tilt: f64,
    pub hfov_rad: f64,
    pub vfov_rad: f64,
    pub width: u32,
    pub height: u32,
    pub range_m: f64,
    pub ceiling_m: f64,
}

/// An 8-bit RGB image, rows top to bottom.
#[derive(Debug, Clone)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

fn base_colour(kind: Kind) -> [f32; 3] {
    match kind {
        Kind::Wall => [200.0, 196.0, 186.0],
        Kind::Door => [150.0, 105.0, 60.0],
        Kind::Furniture => [160.0, 110.0, 70.0],
        Kind::Shaft => [150.0, 160.0, 175.0],
        Kind::Obstacle => [230.0, 140.0, 30.0],
        Kind::Person => [210.0, 70.0, 70.0],
        Kind::Robot => [60.0, 100.0, 220.0],
    }
}

/// Renders `view`, ignoring `own_body` (the camera's robot).
pub fn render(query: &QueryPipeline<'_>, view: &View, own_body: Option<RigidBodyHandle>) -> Image {
    let (w, h) = (view.width as usize, view.height as usize);
    let mut rgb = vec![0u8; w * h * 3];
    let mut filter = QueryFilter::default();
    if let Some(b) = own_body {
        filter = filter.exclude_rigid_body(b);
    }
    let q = query.with_filter(filter);
    let origin = Vector::new(view.x as f32, view.y as f32);
    // Elevation of each row, shared by every column.
    let rows: Vec<f64> = (0..h)
        .map(|r| view.tilt + (0.5 - (r as f64 + 0.5) / h as f64) * view.vfov_rad)
        .collect();
    let mut hits: Vec<(f32, Tag)> = Vec::new();
    for c in 0..w {
        let bearing = view.yaw + (0.5 - (c as f64 + 0.5) / w as f64) * view.hfov_rad;
        let (dx, dy) = (bearing.cos(), bearing.sin());
        let ray = Ray::new(origin, Vector::new(dx as f32, dy as f32));
        hits.clear();
        hits.extend(
            q.intersect_ray(ray, view.range_m as f32, true)
                .filter_map(|(_, co, hit)| Tag::of(co).map(|t| (hit.time_of_impact, t))),
        );
        hits.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (r, &elev) in rows.iter().enumerate() {
            let px = pixel(view, &hits, elev, (dx, dy));
            let i = (r * w + c) * 3;
            for (o, v) in rgb[i..i + 3].iter_mut().zip(px) {
                *o = v.clamp(0.0, 255.0) as u8;
            }
        }
    }
    Image {
        width: view.width,
        height: view.height,
        rgb,
    }
}

/// The colour of the pixel at elevation `elev` in the column looking along the unit
/// `(dx, dy)`, whose ray meets `hits` (distance, what): the nearest thing at the pixel's
/// height before the floor or ceiling, else the tiled floor, the ceiling, or the dark.
fn pixel(view: &View, hits: &[(f32, Tag)], elev: f64, (dx, dy): (f64, f64)) -> [f32; 3] {
    let tan = elev.tan();
    // Horizontal distance at which this pixel's ray meets the floor or the ceiling.
    let plane_d = if tan < 0.0 {
        view.z_m / -tan
    } else if tan > 0.0 {
        (view.ceiling_m - view.z_m) / tan
    } else {
        f64::INFINITY
    };
    let object = hits.iter().find_map(|&(d, tag)| {
        let d = f64::from(d);
        let z = view.z_m + d * tan;
        (d < plane_d && tag.contains(z as f32)).then_some((d, z, tag.kind))
    });
    match object {
        Some((d, z, kind)) => {
            let k = shade(d / elev.cos()) * (0.8 + 0.1 * z.clamp(0.0, 2.0));
            base_colour(kind).map(|v| v * k as f32)
        }
        None if tan < 0.0 && plane_d <= view.range_m => {
            let (fx, fy) = (view.x + dx * plane_d, view.y + dy * plane_d);
            let tile = (fx.floor() as i64 + fy.floor() as i64).rem_euclid(2);
            let base = if tile == 0 { 120.0 } else { 95.0 };
            let k = shade(plane_d / elev.cos());
            [
                base * k as f32,
                base * 0.95 * k as f32,
                base * 0.85 * k as f32,
            ]
        }
        None if tan > 0.0 => [225.0, 228.0, 232.0],
        None => [40.0, 40.0, 45.0],
    }
}

fn shade(dist_m: f64) -> f64 {
    1.0 / (1.0 + 0.12 * dist_m)
}

/// Why an image could not be encoded.
#[derive(Debug, thiserror::Error)]
#[error("could not encode the camera image as {format}: {detail}")]
pub struct EncodeError {
    pub format: &'static str,
    pub detail: String,
}

impl Image {
    pub fn to_png(&self) -> Result<Vec<u8>, EncodeError> {
        let err = |e: png::EncodingError| EncodeError {
            format: "png",
            detail: e.to_string(),
        };
        let mut out = Vec::new();
        let mut enc = png::Encoder::new(&mut out, self.width, self.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(err)?;
        writer.write_image_data(&self.rgb).map_err(err)?;
        writer.finish().map_err(err)?;
        Ok(out)
    }

    pub fn to_jpeg(&self, quality: u8) -> Result<Vec<u8>, EncodeError> {
        let err = |detail: String| EncodeError {
            format: "jpeg",
            detail,
        };
        let (w, h) = (
            u16::try_from(self.width).map_err(|e| err(e.to_string()))?,
            u16::try_from(self.height).map_err(|e| err(e.to_string()))?,
        );
        let mut out = Vec::new();
        jpeg_encoder::Encoder::new(&mut out, quality.clamp(1, 100))
            .encode(&self.rgb, w, h, jpeg_encoder::ColorType::Rgb)
            .map_err(|e| err(e.to_string()))?;
        Ok(out)
    }
}
