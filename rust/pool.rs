//! Rayon thread pools, shared by the batch environment ([`crate::batch`]) and the
//! sensitivity kernels ([`crate::analysis`]): a leaf, so that neither depends on the other.

use crate::error::{CoreError, CoreResult};

/// A rayon pool of `threads` threads (`None` for one or zero: the work runs on the
/// caller's thread).
pub(crate) fn build_pool(threads: usize) -> CoreResult<Option<rayon::ThreadPool>> {
    if threads <= 1 {
        return Ok(None);
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map(Some)
        .map_err(|e| CoreError::config("threads", e.to_string()))
}
