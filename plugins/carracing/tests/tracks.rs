//! Track generation against Gymnasium 1.4.0: tile counts, start poses, kerbs, lengths and the
//! seed-0 polygons.

mod common;

use rlrt_carracing::rng::NumpyRng;
use rlrt_carracing::track::{PolyKind, Track};

#[test]
fn tile_counts_of_seeds_0_to_9_are_exact() {
    let m = common::metrics();
    let want: Vec<u64> = m["tracks"]["tiles_seeds_0_9"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    let got: Vec<u64> = (0..10)
        .map(|s| Track::generate(&mut NumpyRng::new(s)).len() as u64)
        .collect();
    assert_eq!(got, want);
}

#[test]
fn seeds_0_to_99_match_gymnasium() {
    // tracks_seeds_0_99.json: measured with gymnasium 1.4.0 (gen_tracks.py beside it).
    let refs = common::json("tracks_seeds_0_99.json");
    let m = common::metrics();
    let mut lengths = Vec::new();
    let mut retries = 0;
    let mut max_start_err = 0f64;
    for r in refs.as_array().unwrap() {
        let seed = r["seed"].as_u64().unwrap();
        let t = Track::generate(&mut NumpyRng::new(seed));
        assert_eq!(
            t.len() as u64,
            r["tiles"].as_u64().unwrap(),
            "tiles of seed {seed}"
        );
        assert_eq!(
            t.kerbs.len() as u64,
            r["kerbs"].as_u64().unwrap(),
            "kerbs of seed {seed}"
        );
        let s = r["start"].as_array().unwrap();
        let p = t.points[0];
        for (a, b) in [p.beta, p.x, p.y].iter().zip(s) {
            max_start_err = max_start_err.max((a - b.as_f64().unwrap()).abs());
        }
        assert!(
            (t.length() - r["length"].as_f64().unwrap()).abs() < 1e-6,
            "length of seed {seed}"
        );
        lengths.push(t.length());
        retries += (t.attempts > 1) as u32;
    }
    assert!(max_start_err < 1e-9, "start pose error {max_start_err}");
    let mean = lengths.iter().sum::<f64>() / lengths.len() as f64;
    let want = m["tracks"]["track_length_m_mean"].as_f64().unwrap();
    assert!(
        (mean / want - 1.0).abs() < 0.005,
        "mean length {mean} vs {want}"
    );
    assert_eq!(
        retries,
        m["tracks"]["seeds_needing_retry"].as_u64().unwrap() as u32
    );
}

#[test]
fn seed0_polygons_match_the_exported_scene() {
    let scene = common::json("scene_seed0.json");
    let want = scene["road_poly"].as_array().unwrap();
    let t = Track::generate(&mut NumpyRng::new(0));
    let got = t.draw_order();
    assert_eq!(got.len(), want.len());
    let mut max_err = 0f64;
    for (g, w) in got.iter().zip(want) {
        for (p, q) in g.quad.iter().zip(w.as_array().unwrap()) {
            for k in 0..2 {
                max_err = max_err.max((p[k] - q[k].as_f64().unwrap()).abs());
            }
        }
    }
    assert!(max_err < 1e-9, "max vertex error {max_err}");
    // The colours Gymnasium had before any contact: 102/104/107 striping, kerbs white/red.
    let colours = scene["frames"][0]["road_colors"].as_array().unwrap();
    for (g, c) in got.iter().zip(colours) {
        if let PolyKind::Kerb { white } = g.kind {
            let red = c[1].as_u64().unwrap() == 0;
            assert_eq!(white, !red);
        }
    }
}
