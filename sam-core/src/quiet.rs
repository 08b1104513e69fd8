//! Running third-party decoders that may panic on malformed input, with the panic turned into
//! an error and no panic message printed.

use std::cell::Cell;
use std::sync::Once;

thread_local! {
    static QUIET: Cell<bool> = const { Cell::new(false) };
}

/// Runs `f`, returning `Err(message)` if it panics. While `f` runs on this thread, the panic
/// hook stays silent for this thread's panics; every other panic (other threads, other times)
/// goes to the hook that was installed before the first call.
///
/// For decoders of untrusted files written by others (burn's record decoder, the HDF5 reader)
/// that are known to panic on some malformed inputs instead of returning an error: a hostile
/// file must give a clear error, not abort the program or print a backtrace.
///
/// ```
/// let r = sam_core::catch_panic_quietly(|| -> u32 { panic!("bad header") });
/// assert_eq!(r.unwrap_err(), "bad header");
/// assert_eq!(sam_core::catch_panic_quietly(|| 7), Ok(7));
/// ```
pub fn catch_panic_quietly<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET.with(Cell::get) {
                previous(info);
            }
        }));
    });
    let was = QUIET.with(|q| q.replace(true));
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    QUIET.with(|q| q.set(was));
    r.map_err(|panic| {
        panic
            .downcast_ref::<&str>()
            .map(|s| (*s).to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "malformed input".into())
    })
}
