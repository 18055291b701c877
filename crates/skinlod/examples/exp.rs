use skinlod::metric::{MetricOptions, Reference};
use skinlod::{models, simplify, Method, SimplifyOptions, Target};
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let name = &a[1];
    let res: f64 = a[2].parse().unwrap();
    let target: usize = a[3].parse().unwrap();
    let m = models::by_name(name, res, 8).unwrap();
    let r = Reference::new(&m.mesh, &m.poses, &MetricOptions::default());
    let env = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .map(|s| s.parse().unwrap())
            .unwrap_or(d)
    };
    for method in Method::ALL {
        let o = SimplifyOptions {
            method,
            regularization: env("REG", 1e-3),
            regularize_vertices: env("RV", 1e-3),
            border_weight: env("BW", 1.0),
            iterations: env("IT", 4.0) as usize,
            ..Default::default()
        };
        let t = std::time::Instant::now();
        let out = simplify(&m.mesh, &m.poses.fit, Target::Triangles(target), &o).unwrap();
        let e = r.evaluate(&out);
        println!(
            "{:12} {:6} fit {:.5} held {:.5} max {:.4}  {:.2}s",
            method.name(),
            out.triangle_count(),
            e.fit.rms * 100.0,
            e.heldout.rms * 100.0,
            e.heldout.max * 100.0,
            t.elapsed().as_secs_f64()
        );
    }
}
