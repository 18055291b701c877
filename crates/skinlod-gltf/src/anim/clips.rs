//! Animation clips: reading their channels, sampling them (glTF Appendix C) and choosing
//! the clips a run asks for.

use super::skeleton::Local;
use super::ClipSelector;
use crate::doc::Doc;
use crate::error::{ErrorKind, KResult};
use glam::{DQuat, DVec3};
use gltf::json;
use json::animation::{Interpolation, Property};
use json::validation::Checked;

/// One node TRS channel with its keys.
#[derive(Clone, Debug)]
struct Channel {
    node: usize,
    property: Property,
    interpolation: Interpolation,
    times: Vec<f64>,
    values: Vec<f64>,
    comps: usize,
}

/// An animation's node TRS channels (`weights` channels move no bone and are left out).
#[derive(Clone, Debug)]
pub(crate) struct Clip {
    pub(crate) name: String,
    channels: Vec<Channel>,
    pub(crate) start: f64,
    pub(crate) end: f64,
}

impl Clip {
    /// The `n` times [`crate::sample_poses`] samples: uniform from start to end, both included.
    pub(crate) fn sample_times(&self, n: usize) -> Vec<f64> {
        let n = n.max(1);
        (0..n)
            .map(|i| {
                if n == 1 {
                    self.start
                } else {
                    self.start + (self.end - self.start) * i as f64 / (n - 1) as f64
                }
            })
            .collect()
    }

    /// Every keyframe time of every node channel, sorted, exact duplicates removed.
    pub(crate) fn keyframe_times(&self) -> Vec<f64> {
        let mut t: Vec<f64> = self
            .channels
            .iter()
            .flat_map(|c| c.times.iter().copied())
            .collect();
        t.sort_by(f64::total_cmp);
        t.dedup();
        if t.is_empty() {
            t.push(self.start);
        }
        t
    }
}

/// Reads animation `a`, every accessor and index checked.
pub(crate) fn load_clip(doc: &Doc, a: usize) -> KResult<Clip> {
    let anim = &doc.root.animations[a];
    let name = anim
        .name
        .clone()
        .unwrap_or_else(|| format!("animation {a}"));
    let mut channels = Vec::new();
    let (mut start, mut end) = (f64::INFINITY, f64::NEG_INFINITY);
    for (c, ch) in anim.channels.iter().enumerate() {
        let ctx = format!("animation {a} '{name}', channel {c}");
        let property = match ch.target.path {
            Checked::Valid(Property::MorphTargetWeights) => continue,
            Checked::Valid(p) => p,
            Checked::Invalid => {
                return Err(ErrorKind::Animation(format!("{ctx}: invalid target path")))
            }
        };
        let node = ch.target.node.value();
        if node >= doc.root.nodes.len() {
            return Err(ErrorKind::Animation(format!(
                "{ctx}: targets node {node}, which does not exist"
            )));
        }
        let Some(sampler) = anim.samplers.get(ch.sampler.value()) else {
            return Err(ErrorKind::Animation(format!(
                "{ctx}: sampler {} does not exist",
                ch.sampler.value()
            )));
        };
        let interpolation = match sampler.interpolation {
            Checked::Valid(i) => i,
            Checked::Invalid => {
                return Err(ErrorKind::Animation(format!(
                    "{ctx}: invalid interpolation"
                )))
            }
        };
        let input = doc.read_accessor(sampler.input.value(), true, &format!("{ctx}, input"))?;
        let output = doc.read_accessor(sampler.output.value(), true, &format!("{ctx}, output"))?;
        let comps = if property == Property::Rotation { 4 } else { 3 };
        if input.comps != 1 || output.comps != comps {
            return Err(ErrorKind::Animation(format!(
                "{ctx}: input must be SCALAR and output {} for {property:?}",
                if comps == 4 { "VEC4" } else { "VEC3" }
            )));
        }
        let per_key = if interpolation == Interpolation::CubicSpline {
            3
        } else {
            1
        };
        if input.count == 0 || output.count != input.count * per_key {
            return Err(ErrorKind::Animation(format!(
                "{ctx}: {} keyframe times but {} output values (expected {} for {interpolation:?})",
                input.count,
                output.count,
                input.count * per_key
            )));
        }
        if input.values.iter().any(|t| !t.is_finite())
            || output.values.iter().any(|v| !v.is_finite())
        {
            return Err(ErrorKind::Animation(format!(
                "{ctx}: keyframe times or values are not finite"
            )));
        }
        if input.values.windows(2).any(|w| w[1] < w[0]) {
            return Err(ErrorKind::Animation(format!(
                "{ctx}: keyframe times are not increasing"
            )));
        }
        start = start.min(input.values[0]);
        end = end.max(input.values[input.count - 1]);
        channels.push(Channel {
            node,
            property,
            interpolation,
            times: input.values,
            values: output.values,
            comps,
        });
    }
    if channels.is_empty() {
        start = 0.0;
        end = 0.0;
    }
    Ok(Clip {
        name,
        channels,
        start,
        end,
    })
}

impl Channel {
    /// The channel's value at time `t` (glTF Appendix C), clamped outside the key range.
    fn sample(&self, t: f64) -> [f64; 4] {
        let k = self.times.len();
        let c = self.comps;
        let cubic = self.interpolation == Interpolation::CubicSpline;
        // Value j of key i: cubic samplers store (in-tangent, value, out-tangent) per key.
        let key = |i: usize, part: usize| -> [f64; 4] {
            let base = if cubic { (3 * i + part) * c } else { i * c };
            let mut v = [0.0; 4];
            v[..c].copy_from_slice(&self.values[base..base + c]);
            v
        };
        if t <= self.times[0] || k == 1 {
            return self.finish(key(0, 1));
        }
        if t >= self.times[k - 1] {
            return self.finish(key(k - 1, 1));
        }
        let i = self
            .times
            .partition_point(|&x| x <= t)
            .saturating_sub(1)
            .min(k - 2);
        let (t0, t1) = (self.times[i], self.times[i + 1]);
        let dt = t1 - t0;
        let s = if dt > 0.0 {
            ((t - t0) / dt).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let v = match self.interpolation {
            Interpolation::Step => key(i, 1),
            Interpolation::Linear => {
                let (a, b) = (key(i, 1), key(i + 1, 1));
                if self.property == Property::Rotation {
                    let qa = DQuat::from_array(a).normalize();
                    let mut qb = DQuat::from_array(b).normalize();
                    if qa.dot(qb) < 0.0 {
                        qb = -qb;
                    }
                    qa.slerp(qb, s).to_array()
                } else {
                    std::array::from_fn(|j| a[j] + (b[j] - a[j]) * s)
                }
            }
            Interpolation::CubicSpline => {
                let (v0, b0) = (key(i, 1), key(i, 2));
                let (a1, v1) = (key(i + 1, 0), key(i + 1, 1));
                let s2 = s * s;
                let s3 = s2 * s;
                let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
                let h10 = s3 - 2.0 * s2 + s;
                let h01 = -2.0 * s3 + 3.0 * s2;
                let h11 = s3 - s2;
                // Tangents are stored per unit time and scale with the key interval.
                std::array::from_fn(|j| {
                    h00 * v0[j] + h10 * dt * b0[j] + h01 * v1[j] + h11 * dt * a1[j]
                })
            }
        };
        self.finish(v)
    }

    fn finish(&self, v: [f64; 4]) -> [f64; 4] {
        if self.property == Property::Rotation {
            let q = DQuat::from_array(v);
            if q.length_squared() > 0.0 {
                return q.normalize().to_array();
            }
            return DQuat::IDENTITY.to_array();
        }
        v
    }
}

/// Sets the animated parts of `locals` to `clip`'s values at time `t`.
pub(super) fn apply_clip(clip: &Clip, t: f64, locals: &mut [Local]) {
    for ch in &clip.channels {
        let v = ch.sample(t);
        let mut trs = locals[ch.node].trs();
        match ch.property {
            Property::Translation => trs.t = DVec3::new(v[0], v[1], v[2]),
            Property::Rotation => trs.r = DQuat::from_array(v),
            Property::Scale => trs.s = DVec3::new(v[0], v[1], v[2]),
            Property::MorphTargetWeights => {}
        }
        locals[ch.node] = Local::Trs(trs);
    }
}

/// The animation indices `sel` names, in its order without repeats (`None` = all).
pub(crate) fn resolve_clips(doc: &Doc, sel: &Option<Vec<ClipSelector>>) -> KResult<Vec<usize>> {
    let n = doc.root.animations.len();
    let Some(sel) = sel else {
        return Ok((0..n).collect());
    };
    let names: Vec<String> = doc
        .root
        .animations
        .iter()
        .enumerate()
        .map(|(i, a)| a.name.clone().unwrap_or_else(|| format!("animation {i}")))
        .collect();
    let mut out = Vec::new();
    for s in sel {
        let idx = match s {
            ClipSelector::Index(i) => Some(*i).filter(|&i| i < n),
            ClipSelector::Name(name) => names
                .iter()
                .position(|x| x == name)
                .or_else(|| name.trim().parse::<usize>().ok().filter(|&i| i < n)),
        };
        match idx {
            Some(i) => {
                if !out.contains(&i) {
                    out.push(i)
                }
            }
            None => {
                return Err(ErrorKind::Animation(format!(
                    "no clip {s}; the file has {}",
                    if names.is_empty() {
                        "no animations".to_string()
                    } else {
                        format!("[{}]", names.join(", "))
                    }
                )))
            }
        }
    }
    Ok(out)
}
