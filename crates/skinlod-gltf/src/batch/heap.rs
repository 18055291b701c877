//! The heap of a batch worker, counted and capped: `--max-memory` without an external tool.
//!
//! [`Counting`] is an allocator for a program's `#[global_allocator]` (the CLI's and the
//! Python module's): it forwards to the system allocator and keeps the live bytes and their
//! peak (`skinlod bench`'s peak memory). With [`set_heap_limit`], an allocation that would
//! take the live bytes over the limit ends the process at once with exit code
//! [`OVER_MEMORY_EXIT`] and a one-line message on stderr, so the batch driver can tell
//! "too big for the limit" from a crash; unwinding is no option inside an allocator, and
//! a failing allocation would abort with a message the driver could not tell apart. An
//! allocation the system refuses (out of memory, a `ulimit -v`) ends the process the same
//! way, with [`OUT_OF_MEMORY_EXIT`] and a message saying so, instead of Rust's abort.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};

/// The system allocator, counting live bytes and their peak, and enforcing
/// [`set_heap_limit`].
pub struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
static LIMIT: AtomicUsize = AtomicUsize::new(usize::MAX);

/// Exit code of a process whose heap went over its [`set_heap_limit`].
pub const OVER_MEMORY_EXIT: i32 = 86;

/// Caps the heap of this process at `bytes` (where [`Counting`] is the global allocator).
pub fn set_heap_limit(bytes: usize) {
    LIMIT.store(bytes, Relaxed);
}

fn grew(by: usize) {
    let now = LIVE.fetch_add(by, Relaxed) + by;
    PEAK.fetch_max(now, Relaxed);
    if now > LIMIT.load(Relaxed) {
        over_limit();
    }
}

/// Exit code of a process that ran out of memory (an allocation the system refused: the
/// machine's memory, or a `ulimit -v`), instead of Rust's abort.
pub const OUT_OF_MEMORY_EXIT: i32 = 87;

/// An allocation of `size` bytes was refused: says so on stderr, without allocating, and
/// ends the process with [`OUT_OF_MEMORY_EXIT`]. Rust would abort with a core dump and a
/// half-printed backtrace; a user should read what happened and that nothing was written
/// (every output goes through a temporary file, and the process ends before renaming it).
#[cold]
fn out_of_memory(size: usize) -> ! {
    let mut digits = [0u8; 20];
    let mut at = digits.len();
    let mut n = size;
    loop {
        at -= 1;
        digits[at] = b'0' + (n % 10) as u8;
        n /= 10;
        if n == 0 {
            break;
        }
    }
    const HEAD: &[u8] = b"error: out of memory: an allocation of ";
    const TAIL: &[u8] = b" bytes was refused (the machine's memory or the process's limit); nothing was written. Fewer fit poses (--fit-poses), fewer report samples (--samples) or a smaller input need less.\n";
    // SAFETY: writes static and stack buffers to stderr and ends the process without
    // running destructors or atexit handlers, which could allocate again.
    unsafe {
        libc::write(2, HEAD.as_ptr().cast(), HEAD.len());
        libc::write(2, digits[at..].as_ptr().cast(), digits.len() - at);
        libc::write(2, TAIL.as_ptr().cast(), TAIL.len());
        libc::_exit(OUT_OF_MEMORY_EXIT)
    }
}

#[cold]
fn over_limit() -> ! {
    const MESSAGE: &[u8] = b"skinlod: the heap went over the memory limit\n";
    // SAFETY: writes a static buffer to stderr and ends the process without running
    // destructors or atexit handlers, which could allocate again.
    unsafe {
        libc::write(2, MESSAGE.as_ptr().cast(), MESSAGE.len());
        libc::_exit(OVER_MEMORY_EXIT)
    }
}

// SAFETY: every call is forwarded to `System` unchanged; the counters only observe sizes.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = System.alloc(layout);
        if p.is_null() {
            out_of_memory(layout.size());
        }
        grew(layout.size());
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = System.alloc_zeroed(layout);
        if p.is_null() {
            out_of_memory(layout.size());
        }
        grew(layout.size());
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout);
        LIVE.fetch_sub(layout.size(), Relaxed);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = System.realloc(ptr, layout, new_size);
        if p.is_null() {
            out_of_memory(new_size);
        }
        LIVE.fetch_sub(layout.size(), Relaxed);
        grew(new_size);
        p
    }
}

/// Starts a measurement: the peak is reset to what is live now, which is returned.
pub fn reset_peak() -> usize {
    let live = LIVE.load(Relaxed);
    PEAK.store(live, Relaxed);
    live
}

/// The most bytes live at once since [`reset_peak`] returned `base`, above `base`.
pub fn peak_since(base: usize) -> usize {
    PEAK.load(Relaxed).saturating_sub(base)
}
