use skinlod::{models, simplify, Method, SimplifyOptions, Target};
use std::time::Instant;
fn main() {
    let name = std::env::args().nth(1).unwrap_or("column".into());
    let res: f64 = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(1.0);
    let target: usize = std::env::args()
        .nth(3)
        .map(|s| s.parse().unwrap())
        .unwrap_or(2000);
    let t0 = Instant::now();
    let m = models::by_name(&name, res, 4).unwrap();
    println!(
        "{} tris {} verts {} gen {:?}",
        name,
        m.mesh.triangle_count(),
        m.mesh.vertex_count(),
        t0.elapsed()
    );
    let mut vol = 0.0;
    for t in m.mesh.vertex_triangles() {
        let p = |i: usize| m.mesh.positions[t[i] as usize];
        vol += p(0).dot(p(1).cross(p(2))) / 6.0;
    }
    println!("signed volume {vol}");
    for method in Method::ALL {
        let t0 = Instant::now();
        let out = simplify(
            &m.mesh,
            &m.poses.fit,
            Target::Triangles(target),
            &SimplifyOptions {
                method,
                ..Default::default()
            },
        )
        .unwrap();
        println!(
            "{:12} -> {} tris, {} max infl, {:?}",
            method.name(),
            out.triangle_count(),
            out.max_influences(),
            t0.elapsed()
        );
    }
}
