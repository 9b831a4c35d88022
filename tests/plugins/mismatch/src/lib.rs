//! Test plugin: a declaration written by hand with a foreign ABI fingerprint and framework
//! version, as if built against other rlrt sources. The host must refuse it before calling
//! `register` (which would panic if it were called).

use rlrt_core::plugin::{ManifestFields, PluginDeclaration, StaticStr};

fn register(_: &mut rlrt_core::Registrar<'_>) -> Result<(), String> {
    panic!("the host called a plugin whose declaration does not match")
}

// The mismatched manifest, which the host reads from the file before loading it.
rlrt_core::export_manifest!(ManifestFields {
    abi_fingerprint: "0123456789abcdef",
    framework_version: "0.0.1-other",
    ..ManifestFields::this_core("rlrt-test-mismatch", "0.0.1")
});

/// The mismatched declaration.
#[export_name = "rlrt_plugin_rlrt_test_mismatch"]
pub static DECLARATION: PluginDeclaration = PluginDeclaration {
    abi_fingerprint: StaticStr::new("0123456789abcdef"),
    framework_version: StaticStr::new("0.0.1-other"),
    ..PluginDeclaration::new("rlrt-test-mismatch", "0.0.1", register)
};
