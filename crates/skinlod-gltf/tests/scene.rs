//! Whole-scene posing (`ScenePoser`) and pose sources, on hand-built glTF files.

mod common;

use common::{skinned_quad, write_glb, AnimSpec, Bin, Scratch};
use glam::{DAffine3, DMat4, DQuat, DVec3};
use serde_json::{json, Value};
use skinlod_gltf::{
    load, posed_scene, sample_poses, select_clips, skin_matrices_at, ClipSelector, MeshInstance,
    PoseOptions, PoseSource, ScenePoser,
};

const DEG: f64 = std::f64::consts::PI / 180.0;

fn bend(times: Vec<f32>, degrees: &[f64]) -> AnimSpec {
    let values = degrees
        .iter()
        .flat_map(|d| {
            let h = d * DEG / 2.0;
            [0.0, 0.0, h.sin() as f32, h.cos() as f32]
        })
        .collect();
    AnimSpec {
        interpolation: "LINEAR",
        path: "rotation",
        times,
        values,
    }
}

fn write(dir: &Scratch, name: &str, doc: &Value, bin: &[u8]) -> skinlod_gltf::Asset {
    let path = dir.path(name);
    write_glb(&path, doc, bin);
    load(&path).unwrap()
}

fn close(a: DVec3, b: DVec3, tol: f64) -> bool {
    (a - b).abs().max_element() <= tol
}

/// Linear blend skinning by hand with the raw skin matrices of `skin_matrices_at`.
fn manual_skin(asset: &skinlod_gltf::Asset, clip: Option<usize>, t: f64) -> Vec<DVec3> {
    let s = skin_matrices_at(asset, 0, clip, t).unwrap();
    let m = &asset.parts[0].mesh;
    m.positions
        .iter()
        .zip(&m.influences)
        .map(|(&p, inf)| {
            inf.0
                .iter()
                .map(|&(b, w)| s[b as usize].transform_point3(p) * w)
                .sum()
        })
        .collect()
}

#[test]
fn skinned_scene_matches_hand_skinning_and_ignores_the_node_transform() {
    let dir = Scratch::new("scene-skinned");
    let (mut doc, bin) = skinned_quad(Some(bend(vec![0.0, 1.0], &[0.0, 90.0])));
    // The spec says a skinned mesh node's own transform is ignored.
    doc["nodes"][2]["translation"] = json!([5.0, 6.0, 7.0]);
    let asset = write(&dir, "quad.glb", &doc, &bin);
    let poser = ScenePoser::new(&asset).unwrap();
    assert_eq!(
        poser.instances(),
        &[MeshInstance {
            node: 2,
            mesh: 0,
            skin: Some(0)
        }]
    );
    assert_eq!(poser.triangle_count(), 2);
    assert_eq!(poser.max_influences(), 1);
    assert_eq!(poser.clip_count(), 1);
    assert_eq!(poser.clip_range(0).unwrap(), (0.0, 1.0));
    assert_eq!(poser.keyframe_times(0).unwrap(), vec![0.0, 1.0]);
    assert_eq!(
        poser.sample_times(0, 5).unwrap(),
        vec![0.0, 0.25, 0.5, 0.75, 1.0]
    );

    // Rest pose: the bind positions (the IBMs invert the rest joints).
    let rest = poser.pose(None, 0.0).unwrap();
    assert_eq!(rest.triangle_count(), 2);
    for (a, b) in rest.positions.iter().zip(&asset.parts[0].mesh.positions) {
        assert!(close(*a, *b, 1e-12), "{a} vs {b}");
    }
    for t in [0.0, 0.3, 0.5, 1.0] {
        let soup = poser.pose(Some(0), t).unwrap();
        let want = manual_skin(&asset, Some(0), t);
        assert_eq!(soup.positions.len(), want.len());
        for (a, b) in soup.positions.iter().zip(&want) {
            assert!(close(*a, *b, 1e-12), "t={t}: {a} vs {b}");
        }
        assert_eq!(soup.triangles, asset.parts[0].mesh.vertex_triangles());
    }
    // At t = 1 joint 1 is turned 90° about Z around (0, 1, 0): vertex (0.5, 2, 0) goes to
    // (-1, 1.5, 0).
    let end = posed_scene(&asset, Some(0), 1.0).unwrap();
    assert!(end
        .positions
        .iter()
        .any(|p| close(*p, DVec3::new(-1.0, 1.5, 0.0), 1e-6)));
    // An animation that does not exist is an error naming the file.
    let e = poser.pose(Some(3), 0.0).unwrap_err();
    assert!(e.to_string().contains("quad.glb"), "{e}");
}

/// One triangle mesh, used by `nodes` (JSON node objects; the scene lists `roots`).
fn rigid_doc(nodes: Value, roots: Value) -> (Value, Vec<u8>) {
    let mut bin = Bin::default();
    let pos: Vec<f32> = vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
    let p = bin.floats(
        &pos,
        3,
        "VEC3",
        json!({"min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]}),
    );
    let mut doc = json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": roots}],
        "nodes": nodes,
        "meshes": [{"primitives": [{"attributes": {"POSITION": p}}]}],
    });
    doc["accessors"] = Value::from(bin.accessors.clone());
    doc["bufferViews"] = Value::from(bin.views.clone());
    doc["buffers"] = json!([{"byteLength": bin.data.len()}]);
    (doc, bin.data)
}

#[test]
fn rigid_instances_use_world_transforms_and_only_drawn_nodes_count() {
    let dir = Scratch::new("scene-rigid");
    let q = DQuat::from_rotation_z(90.0 * DEG);
    let (doc, bin) = rigid_doc(
        json!([
            {"name": "parent", "translation": [10.0, 0.0, 0.0], "scale": [2.0, 2.0, 2.0],
             "children": [1]},
            {"name": "child", "mesh": 0, "rotation": [q.x, q.y, q.z, q.w]},
            {"name": "plain", "mesh": 0, "translation": [0.0, 0.0, 3.0]},
            {"name": "not in the scene", "mesh": 0}
        ]),
        json!([0, 2]),
    );
    let asset = write(&dir, "rigid.glb", &doc, &bin);
    let poser = ScenePoser::new(&asset).unwrap();
    let nodes: Vec<usize> = poser.instances().iter().map(|i| i.node).collect();
    assert_eq!(nodes, vec![1, 2]);
    assert!(poser.instances().iter().all(|i| i.skin.is_none()));
    assert_eq!(poser.triangle_count(), 2);
    assert_eq!(poser.max_influences(), 0);
    let soup = poser.pose(None, 0.0).unwrap();
    let world = DMat4::from_translation(DVec3::new(10.0, 0.0, 0.0))
        * DMat4::from_scale(DVec3::splat(2.0))
        * DMat4::from_quat(q);
    let local = [DVec3::ZERO, DVec3::X, DVec3::Y];
    for (i, &p) in local.iter().enumerate() {
        assert!(close(soup.positions[i], world.transform_point3(p), 1e-12));
        assert!(close(
            soup.positions[3 + i],
            p + DVec3::new(0.0, 0.0, 3.0),
            1e-12
        ));
    }
    assert_eq!(soup.triangles, vec![[0, 1, 2], [3, 4, 5]]);
    assert_eq!(poser.node_world(None, 0.0).unwrap().len(), 4);

    // A file without scenes draws every node.
    let mut doc2 = doc.clone();
    doc2.as_object_mut().unwrap().remove("scene");
    doc2.as_object_mut().unwrap().remove("scenes");
    let asset2 = write(&dir, "noscene.glb", &doc2, &bin);
    assert_eq!(ScenePoser::new(&asset2).unwrap().instances().len(), 3);
}

#[test]
fn rigid_child_of_an_animated_node_follows_it() {
    let dir = Scratch::new("scene-anim-rigid");
    let (mut doc, mut bin) = rigid_doc(json!([{"name": "mover", "mesh": 0}]), json!([0]));
    // Translate node 0 from the origin to (0, 0, 4) over one second.
    let mut b = Bin {
        data: std::mem::take(&mut bin),
        views: serde_json::from_value(doc["bufferViews"].clone()).unwrap(),
        accessors: serde_json::from_value(doc["accessors"].clone()).unwrap(),
    };
    let input = b.floats(
        &[0.0, 1.0],
        1,
        "SCALAR",
        json!({"min": [0.0], "max": [1.0]}),
    );
    let output = b.floats(&[0.0, 0.0, 0.0, 0.0, 0.0, 4.0], 3, "VEC3", json!({}));
    doc["animations"] = json!([{
        "name": "slide",
        "samplers": [{"input": input, "output": output}],
        "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}]
    }]);
    doc["accessors"] = Value::from(b.accessors.clone());
    doc["bufferViews"] = Value::from(b.views.clone());
    doc["buffers"] = json!([{"byteLength": b.data.len()}]);
    let asset = write(&dir, "slide.glb", &doc, &b.data);
    let soup = posed_scene(&asset, Some(0), 0.25).unwrap();
    assert!(close(soup.positions[1], DVec3::new(1.0, 0.0, 1.0), 1e-12));
    assert_eq!(
        select_clips(&asset, Some(&[ClipSelector::from("slide")])).unwrap(),
        vec![0]
    );
    assert_eq!(select_clips(&asset, None).unwrap(), vec![0]);
    let e = select_clips(&asset, Some(&[ClipSelector::from("walk")])).unwrap_err();
    assert!(e.to_string().contains("slide"), "{e}");
}

#[test]
fn pose_sources_are_parallel_to_labels_and_reproduce_the_poses() {
    let dir = Scratch::new("scene-sources");
    let (doc, bin) = skinned_quad(Some(bend(vec![0.0, 1.0], &[0.0, 90.0])));
    let asset = write(&dir, "quad.glb", &doc, &bin);
    let opts = PoseOptions {
        frames_per_clip: 11,
        fit_count: 4,
        ..Default::default()
    };
    let s = sample_poses(&asset, 0, &opts).unwrap();
    assert_eq!(s.fit_sources.len(), s.fit_labels.len());
    assert_eq!(s.heldout_sources.len(), s.heldout_labels.len());
    assert_eq!(s.fit_sources[0], PoseSource::Bind);
    let poser = ScenePoser::new(&asset).unwrap();
    let times = poser.sample_times(0, 11).unwrap();
    let g: DAffine3 = s.normalization;
    for ((pose, label), source) in s
        .poses
        .fit
        .iter()
        .chain(&s.poses.heldout)
        .zip(s.fit_labels.iter().chain(&s.heldout_labels))
        .zip(s.fit_sources.iter().chain(&s.heldout_sources))
        .skip(1)
    {
        let PoseSource::Frame { clip, time } = *source else {
            panic!("{label}: {source:?}");
        };
        assert_eq!(clip, 0);
        assert!(times.contains(&time), "{time} is not a sample time");
        assert_eq!(label, &format!("'bend' t={time:.3}s"));
        // The world-space scene is the normalised pose moved back by G.
        let soup = poser.pose(Some(clip), time).unwrap();
        let mesh = &asset.parts[0].mesh;
        for (a, p) in soup.positions.iter().zip(pose.skin_mesh(mesh)) {
            assert!(close(*a, g.transform_point3(p), 1e-9), "{label}");
        }
    }
}

#[test]
fn a_mesh_used_by_two_skinned_nodes_is_drawn_twice() {
    let dir = Scratch::new("scene-twice");
    let (mut doc, bin) = skinned_quad(None);
    doc["nodes"]
        .as_array_mut()
        .unwrap()
        .push(json!({"name": "copy", "mesh": 0, "skin": 0}));
    doc["scenes"][0]["nodes"] = json!([0, 2, 3]);
    let asset = write(&dir, "twice.glb", &doc, &bin);
    let poser = ScenePoser::new(&asset).unwrap();
    assert_eq!(poser.instances().len(), 2);
    let soup = poser.pose(None, 0.0).unwrap();
    assert_eq!(soup.triangle_count(), 4);
    let n = asset.parts[0].mesh.positions.len();
    assert_eq!(soup.positions[..n], soup.positions[n..]);
    assert!(soup.triangles[2..]
        .iter()
        .flatten()
        .all(|&v| v as usize >= n));
}
