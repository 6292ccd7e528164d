//! Localization against the vector map: a particle filter over the robot's pose on its floor,
//! moved by odometry and weighed by how well the depth scan's endpoints fall on the map.
//!
//! The map's walls (segments) and the furniture parts the sensor's height band cuts are
//! rasterised once per floor into a [`LikelihoodField`]: each cell holds the distance to the
//! nearest such surface. A reading's likelihood is a mixture of a Gaussian around the surface
//! and a constant for what the map does not have (people, a trolley), so unmapped clutter
//! costs little. Randomness (motion noise, resampling) comes from a seeded ChaCha generator:
//! the same inputs give the same estimates.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use umr_map::{Point, Rect, Shape};
use umr_msgs::{Pose, Scan};

use crate::config::LocalizationConfig;
use crate::pose::{compose, wrap};

/// Distance from each cell centre to the nearest mapped surface, capped.
#[derive(Debug, Clone)]
pub struct LikelihoodField {
    origin: Point,
    cell_m: f64,
    nx: usize,
    ny: usize,
    dist: Vec<f32>,
    cap_m: f32,
}

impl LikelihoodField {
    /// Rasterises `shapes` over `bounds` (grown by the cap) with cells of `cell_m`; distances
    /// beyond `cap_m` read as `cap_m`.
    pub fn build(shapes: &[Shape], bounds: Rect, cell_m: f64, cap_m: f64) -> Self {
        let b = bounds.inflate(cap_m + cell_m);
        let nx = ((b.width() / cell_m).ceil() as usize).max(1);
        let ny = ((b.height() / cell_m).ceil() as usize).max(1);
        let mut f = LikelihoodField {
            origin: b.min,
            cell_m,
            nx,
            ny,
            dist: vec![cap_m as f32; nx * ny],
            cap_m: cap_m as f32,
        };
        for s in shapes {
            let r = s.bounds().inflate(cap_m);
            let i0 = (((r.min.x - f.origin.x) / cell_m).floor().max(0.0) as usize).min(nx - 1);
            let j0 = (((r.min.y - f.origin.y) / cell_m).floor().max(0.0) as usize).min(ny - 1);
            let i1 = (((r.max.x - f.origin.x) / cell_m).floor().max(0.0) as usize).min(nx - 1);
            let j1 = (((r.max.y - f.origin.y) / cell_m).floor().max(0.0) as usize).min(ny - 1);
            for j in j0..=j1 {
                let y = f.origin.y + (j as f64 + 0.5) * cell_m;
                for i in i0..=i1 {
                    let x = f.origin.x + (i as f64 + 0.5) * cell_m;
                    let d = s.distance(Point::new(x, y)) as f32;
                    let k = j * nx + i;
                    if d < f.dist[k] {
                        f.dist[k] = d;
                    }
                }
            }
        }
        f
    }

    /// Distance from `(x, y)` to the nearest mapped surface (the cap off the grid).
    #[inline]
    pub fn distance(&self, x: f64, y: f64) -> f32 {
        let fx = (x - self.origin.x) / self.cell_m;
        let fy = (y - self.origin.y) / self.cell_m;
        if !(fx >= 0.0 && fy >= 0.0) {
            return self.cap_m;
        }
        let (i, j) = (fx as usize, fy as usize);
        if i >= self.nx || j >= self.ny {
            return self.cap_m;
        }
        self.dist[j * self.nx + i]
    }

    pub fn cap_m(&self) -> f64 {
        self.cap_m as f64
    }
}

#[derive(Debug, Clone, Copy)]
struct Particle {
    pose: Pose,
    weight: f64,
}

/// The filter's answer: the mean pose and its spread.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub pose: Pose,
    /// Root of the summed x and y variances of the particles, metres.
    pub std_xy_m: f64,
    /// Circular standard deviation of the heading, radians.
    pub std_theta_rad: f64,
}

/// A particle filter over one floor's pose.
#[derive(Debug, Clone)]
pub struct ParticleFilter {
    cfg: LocalizationConfig,
    particles: Vec<Particle>,
    rng: ChaCha8Rng,
    /// Motion since the last scan update (to decide whether a scan is worth using).
    moved_m: f64,
    turned_rad: f64,
    /// Scans used so far.
    pub updates: u64,
}

/// A standard normal draw (Box–Muller), so that only `rand` itself is needed.
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-12);
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

impl ParticleFilter {
    /// Particles spread around `start` by the configured initial sigmas.
    pub fn new(cfg: &LocalizationConfig, start: Pose) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let n = cfg.particles as usize;
        let particles = (0..n)
            .map(|_| Particle {
                pose: Pose {
                    x: start.x + cfg.initial_sigma_m * normal(&mut rng),
                    y: start.y + cfg.initial_sigma_m * normal(&mut rng),
                    theta: wrap(start.theta + cfg.initial_sigma_rad * normal(&mut rng)),
                },
                weight: 1.0 / n as f64,
            })
            .collect();
        ParticleFilter {
            cfg: cfg.clone(),
            particles,
            rng,
            moved_m: f64::INFINITY,
            turned_rad: 0.0,
            updates: 0,
        }
    }

    /// Puts every particle at `pose` with the initial spread (after an elevator ride, or when
    /// told where the robot is).
    pub fn reset(&mut self, pose: Pose) {
        let seed = self.rng.random::<u64>();
        let mut cfg = self.cfg.clone();
        cfg.seed = seed;
        let updates = self.updates;
        *self = ParticleFilter::new(&cfg, pose);
        self.cfg.seed = seed;
        self.updates = updates;
    }

    /// Moves every particle by `delta` (the odometry motion in the robot's previous frame),
    /// with noise proportional to the motion.
    pub fn predict(&mut self, delta: Pose) {
        let d = delta.x.hypot(delta.y);
        let r = delta.theta.abs();
        if d < 1e-9 && r < 1e-9 {
            return;
        }
        self.moved_m += d;
        self.turned_rad += r;
        let c = &self.cfg;
        let st = c.trans_noise_per_m * d + 0.01 * r;
        let sr = c.rot_noise_per_rad * r + c.rot_noise_per_m * d;
        for p in &mut self.particles {
            let noisy = Pose {
                x: delta.x + st * normal(&mut self.rng),
                y: delta.y + st * normal(&mut self.rng),
                theta: delta.theta + sr * normal(&mut self.rng),
            };
            p.pose = compose(p.pose, noisy);
        }
    }

    /// Whether the robot moved enough since the last scan update for a new one to be useful
    /// (updating a still robot again and again makes the filter overconfident).
    pub fn wants_scan(&self) -> bool {
        self.moved_m >= self.cfg.update_min_m || self.turned_rad >= self.cfg.update_min_rad
    }

    /// The scan's rays this filter weighs particles by, (angle, range): `rays_used` of them
    /// spread over the scan, without readings at the range limits.
    fn rays_used(&self, scan: &Scan) -> Vec<(f64, f64)> {
        let n_rays = scan.ranges.len();
        if n_rays == 0 {
            return Vec::new();
        }
        let want = (self.cfg.rays_used as usize).min(n_rays);
        let stride = n_rays as f64 / want as f64;
        let mut rays: Vec<(f64, f64)> = Vec::with_capacity(want);
        for k in 0..want {
            let i = ((k as f64 + 0.5) * stride) as usize;
            if let Some(Some(r)) = scan.ranges.get(i) {
                let r = *r as f64;
                // Readings at the range limits say little about where the surface is.
                if r > scan.range_min_m && r < scan.range_max_m - 0.05 {
                    let a = scan.angle_min + i as f64 * scan.angle_step;
                    rays.push((a, r));
                }
            }
        }
        rays
    }

    /// Weighs the particles by `scan` (ranges in the robot frame, the sensor at the robot's
    /// centre) against `field`, and resamples when the weights have become uneven.
    /// `taken_at` is where the robot was when the scan was taken, in the frame of where the
    /// particles are (the odometry the filter was last moved to): sensors and odometry are not
    /// sampled together, and a scan 20 ms off the odometry of a robot turning at 1.4 rad/s is
    /// 1.6° off. Returns false when the scan had no usable reading.
    pub fn update(&mut self, scan: &Scan, field: &LikelihoodField, taken_at: Pose) -> bool {
        let rays = self.rays_used(scan);
        if rays.is_empty() {
            return false;
        }
        let inv2s2 = 1.0 / (2.0 * self.cfg.hit_sigma_m * self.cfg.hit_sigma_m);
        let z_rand = self.cfg.unexplained_share;
        let z_hit = 1.0 - z_rand;
        // Readings are correlated (neighbouring rays see the same wall); tempering keeps one
        // scan from collapsing the cloud.
        let temper = (8.0 / rays.len() as f64).min(1.0);
        let mut logw: Vec<f64> = Vec::with_capacity(self.particles.len());
        for p in &self.particles {
            let at = compose(p.pose, taken_at);
            let mut l = 0.0;
            for &(a, r) in &rays {
                let (s, c) = (at.theta + a).sin_cos();
                let d = field.distance(at.x + r * c, at.y + r * s) as f64;
                l += (z_hit * (-d * d * inv2s2).exp() + z_rand).ln();
            }
            logw.push(l * temper + p.weight.max(1e-300).ln());
        }
        let max = logw.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let mut sum = 0.0;
        for (p, l) in self.particles.iter_mut().zip(&logw) {
            p.weight = (l - max).exp();
            sum += p.weight;
        }
        for p in &mut self.particles {
            p.weight /= sum;
        }
        let neff = 1.0
            / self
                .particles
                .iter()
                .map(|p| p.weight * p.weight)
                .sum::<f64>();
        if neff < self.particles.len() as f64 * 0.5 {
            self.resample();
        }
        self.moved_m = 0.0;
        self.turned_rad = 0.0;
        self.updates += 1;
        true
    }

    /// Low-variance resampling.
    fn resample(&mut self) {
        let n = self.particles.len();
        let step = 1.0 / n as f64;
        let mut u = self.rng.random::<f64>() * step;
        let mut c = self.particles[0].weight;
        let mut i = 0;
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            while u > c && i + 1 < n {
                i += 1;
                c += self.particles[i].weight;
            }
            out.push(Particle {
                pose: self.particles[i].pose,
                weight: step,
            });
            u += step;
        }
        self.particles = out;
    }

    /// The weighted mean pose and spread.
    pub fn estimate(&self) -> Estimate {
        let (mut x, mut y, mut s, mut c) = (0.0, 0.0, 0.0, 0.0);
        for p in &self.particles {
            x += p.weight * p.pose.x;
            y += p.weight * p.pose.y;
            s += p.weight * p.pose.theta.sin();
            c += p.weight * p.pose.theta.cos();
        }
        let mut var = 0.0;
        for p in &self.particles {
            var += p.weight * ((p.pose.x - x).powi(2) + (p.pose.y - y).powi(2));
        }
        let rlen = s.hypot(c).clamp(1e-12, 1.0);
        Estimate {
            pose: Pose {
                x,
                y,
                theta: s.atan2(c),
            },
            std_xy_m: var.sqrt(),
            std_theta_rad: (-2.0 * rlen.ln()).sqrt(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 10 m × 6 m room with a pillar, as segments and a rect.
    fn room() -> (Vec<Shape>, Rect) {
        let seg = |a: (f64, f64), b: (f64, f64)| Shape::Segment {
            a: Point::new(a.0, a.1),
            b: Point::new(b.0, b.1),
        };
        let shapes = vec![
            seg((0.0, 0.0), (10.0, 0.0)),
            seg((10.0, 0.0), (10.0, 6.0)),
            seg((10.0, 6.0), (0.0, 6.0)),
            seg((0.0, 6.0), (0.0, 0.0)),
            Shape::Rect(Rect::from_corners(
                Point::new(6.0, 2.0),
                Point::new(6.5, 2.5),
            )),
        ];
        let b = Rect::from_corners(Point::new(0.0, 0.0), Point::new(10.0, 6.0));
        (shapes, b)
    }

    /// Ray cast against the room's shapes (exact, by marching: tests only).
    fn cast(shapes: &[Shape], pose: Pose, n: usize, fov: f64, max: f64) -> Scan {
        let step = fov / (n - 1) as f64;
        let ranges = (0..n)
            .map(|i| {
                let a = pose.theta - fov / 2.0 + i as f64 * step;
                let mut t = 0.0;
                while t < max {
                    let p = Point::new(pose.x + t * a.cos(), pose.y + t * a.sin());
                    let d = shapes
                        .iter()
                        .map(|s| s.distance(p))
                        .fold(f64::INFINITY, f64::min);
                    if d < 1e-3 {
                        return Some(t as f32);
                    }
                    t += d.max(1e-3);
                }
                None
            })
            .collect();
        Scan {
            stamp: umr_msgs::SimTime(0),
            angle_min: -fov / 2.0,
            angle_step: step,
            range_min_m: 0.5,
            range_max_m: max,
            ranges,
        }
    }

    #[test]
    fn field_holds_distances_to_the_nearest_surface() {
        let (shapes, b) = room();
        let f = LikelihoodField::build(&shapes, b, 0.05, 1.0);
        assert!((f.distance(0.3, 3.0) - 0.3).abs() < 0.04);
        assert!((f.distance(5.0, 3.0) - 1.0).abs() < 1e-6, "capped");
        assert!(f.distance(6.2, 2.2) < 0.04, "inside the pillar");
        assert_eq!(f.distance(-50.0, 0.0), 1.0);
    }

    #[test]
    fn corrects_an_odometry_error_with_the_scan() {
        let (shapes, b) = room();
        let field = LikelihoodField::build(&shapes, b, 0.05, 1.0);
        let cfg = LocalizationConfig {
            initial_sigma_m: 0.25,
            initial_sigma_rad: 0.08,
            ..LocalizationConfig::default()
        };
        // The robot is truly at `truth` but believes it is 0.2 m off; it turns slowly on the
        // spot and then drives a little, seeing walls and the pillar.
        let mut truth = Pose {
            x: 3.0,
            y: 3.0,
            theta: 0.0,
        };
        let believed = Pose {
            x: 3.2,
            y: 2.85,
            theta: 0.05,
        };
        let mut pf = ParticleFilter::new(&cfg, believed);
        let fov = 57f64.to_radians();
        for k in 0..60 {
            let delta = if k < 40 {
                Pose {
                    x: 0.0,
                    y: 0.0,
                    theta: 0.08,
                }
            } else {
                Pose {
                    x: 0.05,
                    y: 0.0,
                    theta: 0.0,
                }
            };
            truth = compose(truth, delta);
            pf.predict(delta);
            let scan = cast(&shapes, truth, 64, fov, 4.0);
            pf.update(&scan, &field, Pose::default());
        }
        let e = pf.estimate();
        let err = (e.pose.x - truth.x).hypot(e.pose.y - truth.y);
        assert!(
            err < 0.08,
            "error {err:.3} m, estimate {:?} truth {truth:?}",
            e.pose
        );
        assert!(wrap(e.pose.theta - truth.theta).abs() < 0.05);
        assert!(e.std_xy_m < 0.2);
    }

    /// A robot turning on the spot at 1.4 rad/s whose scans are taken 20 ms after the
    /// odometry the filter was moved to: told where the scan was taken, the filter keeps the
    /// heading; weighing the scan as if taken at the odometry's instant, it falls behind.
    #[test]
    fn a_scan_taken_between_odometry_samples_is_placed_where_it_was_taken() {
        let (shapes, b) = room();
        let field = LikelihoodField::build(&shapes, b, 0.05, 1.0);
        let run = |told: bool| {
            let start = Pose {
                x: 3.0,
                y: 3.0,
                theta: 0.0,
            };
            let mut pf = ParticleFilter::new(&LocalizationConfig::default(), start);
            let mut truth = start;
            let step = Pose {
                x: 0.0,
                y: 0.0,
                theta: 1.4 * 0.1,
            };
            let late = Pose {
                x: 0.0,
                y: 0.0,
                theta: 1.4 * 0.02,
            };
            let mut worst: f64 = 0.0;
            for _ in 0..45 {
                truth = compose(truth, step);
                pf.predict(step);
                let scan = cast(&shapes, compose(truth, late), 64, 57f64.to_radians(), 4.0);
                pf.update(&scan, &field, if told { late } else { Pose::default() });
                worst = worst.max(wrap(pf.estimate().pose.theta - truth.theta).abs());
            }
            worst
        };
        let told = run(true);
        let untold = run(false);
        assert!(told < 0.012, "told: heading off by {told:.3} rad");
        assert!(untold > 0.015, "untold: heading off by {untold:.3} rad");
    }

    #[test]
    fn same_seed_same_estimate() {
        let (shapes, b) = room();
        let field = LikelihoodField::build(&shapes, b, 0.05, 1.0);
        let run = || {
            let start = Pose {
                x: 2.0,
                y: 2.0,
                theta: 0.3,
            };
            let mut pf = ParticleFilter::new(&LocalizationConfig::default(), start);
            let mut truth = start;
            for _ in 0..10 {
                let d = Pose {
                    x: 0.1,
                    y: 0.0,
                    theta: 0.02,
                };
                truth = compose(truth, d);
                pf.predict(d);
                pf.update(&cast(&shapes, truth, 64, 1.0, 4.0), &field, Pose::default());
            }
            pf.estimate()
        };
        assert_eq!(run(), run());
    }
}
