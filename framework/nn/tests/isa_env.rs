//! `RLRT_NN_ISA` forces a product path, and bad values are clear errors. One test (the variable
//! is process-wide), in its own test binary.

use rlrt_nn::bf16::{has_avx512bf16, isa_for, Isa, ISA_ENV};
use rlrt_nn::{Precision, QNetSpec, QNetwork};

#[test]
fn rlrt_nn_isa_forces_a_path_and_rejects_what_cannot_run() {
    assert_eq!(ISA_ENV, "RLRT_NN_ISA");
    std::env::remove_var(ISA_ENV);
    let default = isa_for(Precision::Bf16).unwrap();
    let want = if has_avx512bf16() {
        Isa::Avx512Bf16
    } else {
        Isa::Emulated
    };
    assert_eq!(default, want);
    println!("default Bf16 path on this CPU: {}", default.name());
    assert_eq!(isa_for(Precision::F32).unwrap(), Isa::F32);

    std::env::set_var(ISA_ENV, "emulated");
    assert_eq!(isa_for(Precision::Bf16).unwrap(), Isa::Emulated);
    // F32 networks stay f32 whatever the variable says.
    assert_eq!(isa_for(Precision::F32).unwrap(), Isa::F32);

    std::env::set_var(ISA_ENV, "f32");
    assert_eq!(isa_for(Precision::Bf16).unwrap(), Isa::F32);

    std::env::set_var(ISA_ENV, "avx512bf16");
    match isa_for(Precision::Bf16) {
        Ok(isa) => {
            assert!(has_avx512bf16());
            assert_eq!(isa, Isa::Avx512Bf16);
        }
        Err(e) => {
            assert!(!has_avx512bf16());
            let msg = e.to_string();
            assert!(msg.contains("RLRT_NN_ISA=avx512bf16") && msg.contains("no AVX512-BF16"));
            // The network refuses the configuration with the same error instead of crashing.
            let mut q = QNetwork::new(&QNetSpec::nature_cnn(4), 0).unwrap();
            let err = q.set_precision(Precision::Bf16).unwrap_err().to_string();
            assert!(err.contains("RLRT_NN_ISA"), "{err}");
            assert_eq!(q.isa(), Isa::F32);
        }
    }

    std::env::set_var(ISA_ENV, "amx");
    let msg = isa_for(Precision::Bf16).unwrap_err().to_string();
    assert!(msg.contains("AMX"), "{msg}");

    std::env::set_var(ISA_ENV, "avx2");
    for precision in [Precision::F32, Precision::Bf16] {
        let msg = isa_for(precision).unwrap_err().to_string();
        assert!(
            msg.contains("RLRT_NN_ISA") && msg.contains("f32, emulated, avx512bf16, amx"),
            "{msg}"
        );
    }
    std::env::remove_var(ISA_ENV);
}
