//! Files a run writes are never written through a symlink planted where one of them goes.

use anyhow::bail;
use std::path::Path;

/// An error when `path` is a symlink (to anything, or dangling); `Ok` when it is anything else
/// or does not exist.
pub fn refuse_symlink(path: &Path) -> crate::Result<()> {
    if std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink()) {
        bail!(
            "{} is a symlink; rlrt writes run files only into the run directory itself: remove the link",
            path.display()
        );
    }
    Ok(())
}
