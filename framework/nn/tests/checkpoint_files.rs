//! Checkpoint files in the formats of rlrt at commit 8b93cbf load bit for bit. The fixtures were
//! written by that commit's code: `tensors_f32.safetensors` by `rlrt_nn::Tensors::save` (f32,
//! three metadata keys, in the unsorted order a `HashMap` gave them), `arrays_f64.safetensors` by
//! World Models' `Arrays::save` (f64, no metadata; the format of `cmaes.safetensors` and
//! `controller.safetensors`).

use rlrt_nn::checkpoint::Tensors;
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn bits32(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn bits64(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn an_f32_checkpoint_with_metadata_loads() {
    let t = Tensors::<f32>::load(fixture("tensors_f32.safetensors")).unwrap();
    assert_eq!(
        t.names().collect::<Vec<_>>(),
        ["empty", "encoder.0.bias", "encoder.0.weight"]
    );
    let w = t.get_like("encoder.0.weight", &[2, 1, 2, 2]).unwrap();
    let expected = [
        0.5,
        -0.25,
        1e-40,
        -0.0,
        f32::MAX,
        f32::MIN_POSITIVE,
        3.0,
        -7.5,
    ];
    assert_eq!(bits32(w), bits32(&expected));
    assert_eq!(
        bits32(t.get_like("encoder.0.bias", &[2]).unwrap()),
        bits32(&[0.125, -1.0])
    );
    assert_eq!(t.get_like("empty", &[0, 3]).unwrap(), &[] as &[f32]);
    assert_eq!(t.metadata("latent"), Some("32"));
    assert_eq!(t.metadata("batches"), Some("5"));
    assert_eq!(t.metadata("seed"), Some("0"));
    assert!(Tensors::<f64>::load(fixture("tensors_f32.safetensors")).is_err());
    // Saved again (its metadata keys in sorted order), it reads back the same.
    let out = std::env::temp_dir().join(format!(
        "rlrt-nn-tensors-f32-{}.safetensors",
        std::process::id()
    ));
    t.save(&out).unwrap();
    let again = Tensors::<f32>::load(&out).unwrap();
    std::fs::remove_file(&out).unwrap();
    assert_eq!(again, t);
}

#[test]
fn an_f64_checkpoint_loads_and_saves_to_the_same_bytes() {
    let path = fixture("arrays_f64.safetensors");
    let mut t = Tensors::<f64>::load(&path).unwrap();
    let out = std::env::temp_dir().join(format!(
        "rlrt-nn-arrays-f64-{}.safetensors",
        std::process::id()
    ));
    t.save(&out).unwrap();
    let saved = std::fs::read(&out).unwrap();
    std::fs::remove_file(&out).unwrap();
    assert!(
        saved == std::fs::read(&path).unwrap(),
        "the format is unchanged"
    );
    assert_eq!(
        bits64(&t.take("mean", &[3]).unwrap()),
        bits64(&[0.1, -2.5, 1e-300])
    );
    let asked = [f64::MAX, -0.0, 5e-324, 1.0, -1.0, 2.0f64.sqrt()];
    assert_eq!(bits64(&t.take("asked", &[2, 3]).unwrap()), bits64(&asked));
    assert_eq!(t.take("b", &[0]).unwrap(), Vec::<f64>::new());
    assert_eq!(t.names().count(), 0);
}
