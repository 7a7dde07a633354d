//! The log's memory: a zeroed `f64` buffer that a large log takes from huge pages.
//!
//! A seed run logs 3.1 MB. From glibc's malloc it comes either from a freed heap chunk
//! (no page faults) or, when malloc has trimmed the heap top back to the system or
//! mapped the chunk anew, from fresh 4 KiB pages: ~760 minor faults, 1.2–1.5 ms of a
//! 10 ms run on this project's VMs, paid by a process's first two logged runs and by
//! any run after a trim. On Linux a buffer of at least [`HUGE_PAGE`] bytes is therefore
//! its own anonymous mapping, aligned to and rounded up to whole 2 MiB pages and advised
//! `MADV_HUGEPAGE` before its first write (what numpy does for its arrays of 4 MiB and
//! more): two faults for a seed run, at the cost of up to 2 MiB of the last page
//! resident but unused. A dropped mapping of at most [`SPARE_MAX`] bytes is kept as the
//! one spare for the next large buffer that fits it, which is zeroed and reused without
//! a system call or a fault, as malloc reuses a heap chunk it has not trimmed. Where the
//! kernel gives no huge pages (`transparent_hugepage` set to `never`) the mapping faults
//! in 4 KiB pages as the heap would; where the mapping fails, on other systems, and for
//! smaller buffers, the buffer is a `Vec`.

use std::ops::{Deref, DerefMut};

/// The size of a transparent huge page on x86-64 and aarch64 Linux (bytes).
pub const HUGE_PAGE: usize = 2 << 20;

/// The largest mapping kept as the spare (bytes): a long run's log is unmapped.
pub const SPARE_MAX: usize = 64 << 20;

/// A zeroed buffer of `f64` (module doc).
pub struct Buffer {
    storage: Storage,
}

enum Storage {
    Heap(Vec<f64>),
    #[cfg(target_os = "linux")]
    Mapped(mapped::Mapping),
}

impl Buffer {
    /// `len` zeros, on huge pages where the module doc says so.
    pub fn zeroed(len: usize) -> Self {
        #[cfg(target_os = "linux")]
        if len * std::mem::size_of::<f64>() >= HUGE_PAGE {
            if let Some(m) = mapped::Mapping::zeroed(len) {
                return Self {
                    storage: Storage::Mapped(m),
                };
            }
        }
        Self {
            storage: Storage::Heap(vec![0.0; len]),
        }
    }

    /// Whether the buffer is a mapping of its own (else a `Vec`).
    pub fn is_mapped(&self) -> bool {
        !matches!(self.storage, Storage::Heap(_))
    }
}

impl Default for Buffer {
    fn default() -> Self {
        Self {
            storage: Storage::Heap(Vec::new()),
        }
    }
}

impl Deref for Buffer {
    type Target = [f64];

    fn deref(&self) -> &[f64] {
        match &self.storage {
            Storage::Heap(v) => v,
            #[cfg(target_os = "linux")]
            Storage::Mapped(m) => m.as_slice(),
        }
    }
}

impl DerefMut for Buffer {
    fn deref_mut(&mut self) -> &mut [f64] {
        match &mut self.storage {
            Storage::Heap(v) => v,
            #[cfg(target_os = "linux")]
            Storage::Mapped(m) => m.as_mut_slice(),
        }
    }
}

impl Clone for Buffer {
    fn clone(&self) -> Self {
        let mut out = Self::zeroed(self.len());
        out.copy_from_slice(self);
        out
    }
}

impl std::fmt::Debug for Buffer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Buffer")
            .field("len", &self.len())
            .field("mapped", &self.is_mapped())
            .finish()
    }
}

#[cfg(target_os = "linux")]
mod mapped {
    use super::{HUGE_PAGE, SPARE_MAX};
    use std::mem::ManuallyDrop;
    use std::ptr::NonNull;
    use std::sync::Mutex;

    /// The one dropped mapping's pages, kept for reuse (module doc).
    static SPARE: Mutex<Option<Pages>> = Mutex::new(None);

    /// Whole huge pages of an anonymous private mapping, aligned to [`HUGE_PAGE`]; they
    /// are unmapped when this value drops. Nothing else maps them.
    struct Pages {
        ptr: NonNull<f64>,
        /// The mapped bytes (a multiple of [`HUGE_PAGE`]).
        bytes: usize,
    }

    // SAFETY: the pages are owned by this value alone (private, anonymous, never shared),
    // so they may move to and be read from another thread as a `Vec`'s may.
    unsafe impl Send for Pages {}
    unsafe impl Sync for Pages {}

    impl Pages {
        /// A new mapping of `bytes` (whole huge pages), or None if the system refuses it.
        fn map(bytes: usize) -> Option<Self> {
            // One huge page more than needed, so that an aligned run of `bytes` lies in it;
            // the ends outside that run are unmapped again.
            let reserve = bytes.checked_add(HUGE_PAGE)?;
            // SAFETY: a new anonymous mapping at an address of the kernel's choosing; no
            // existing memory is touched.
            let base = unsafe {
                libc::mmap(
                    std::ptr::null_mut(),
                    reserve,
                    libc::PROT_READ | libc::PROT_WRITE,
                    libc::MAP_PRIVATE | libc::MAP_ANONYMOUS,
                    -1,
                    0,
                )
            };
            if base == libc::MAP_FAILED {
                return None;
            }
            let start = (base as usize).next_multiple_of(HUGE_PAGE);
            let head = start - base as usize;
            let tail = reserve - head - bytes;
            // SAFETY: both ranges lie in the mapping just made and are page-aligned (the
            // kernel's base is page-aligned, `start` and `bytes` multiples of 2 MiB).
            unsafe {
                if head > 0 {
                    libc::munmap(base, head);
                }
                if tail > 0 {
                    libc::munmap((start + bytes) as *mut libc::c_void, tail);
                }
                // Advice only: a kernel without transparent huge pages refuses it and
                // the pages stay 4 KiB ones.
                libc::madvise(start as *mut libc::c_void, bytes, libc::MADV_HUGEPAGE);
            }
            Some(Self {
                ptr: NonNull::new(start as *mut f64)?,
                bytes,
            })
        }
    }

    impl Drop for Pages {
        fn drop(&mut self) {
            // SAFETY: exactly the range `map` kept mapped, unmapped once (by its one owner).
            unsafe {
                libc::munmap(self.ptr.as_ptr().cast(), self.bytes);
            }
        }
    }

    /// `len` f64 from the start of a mapping's pages.
    pub(super) struct Mapping {
        /// Taken out only by `drop`, which offers them as the spare.
        pages: ManuallyDrop<Pages>,
        len: usize,
    }

    impl Mapping {
        /// `len` zeros: the spare's pages if they are exactly the huge pages `len` needs,
        /// zeroed, else a new mapping (which reads as zeros); None if the system refuses
        /// it.
        pub(super) fn zeroed(len: usize) -> Option<Self> {
            let bytes = (len.checked_mul(8)?).checked_next_multiple_of(HUGE_PAGE)?;
            let spare = SPARE
                .lock()
                .ok()
                .and_then(|mut s| s.take_if(|p| p.bytes == bytes));
            let reused = spare.is_some();
            let pages = match spare {
                Some(p) => p,
                None => Pages::map(bytes)?,
            };
            let mut m = Self {
                pages: ManuallyDrop::new(pages),
                len,
            };
            if reused {
                m.as_mut_slice().fill(0.0);
            }
            Some(m)
        }

        pub(super) fn as_slice(&self) -> &[f64] {
            // SAFETY: `len` f64 lie in the pages, which are readable, initialised (the
            // kernel's zeros, or a previous owner's numbers overwritten with zeros by
            // `zeroed`) and aligned (2 MiB), and live as long as `self`.
            unsafe { std::slice::from_raw_parts(self.pages.ptr.as_ptr(), self.len) }
        }

        pub(super) fn as_mut_slice(&mut self) -> &mut [f64] {
            // SAFETY: as `as_slice`, and `&mut self` makes the borrow unique.
            unsafe { std::slice::from_raw_parts_mut(self.pages.ptr.as_ptr(), self.len) }
        }

        #[cfg(test)]
        pub(super) fn address(&self) -> usize {
            self.pages.ptr.as_ptr() as usize
        }
    }

    impl Drop for Mapping {
        fn drop(&mut self) {
            // SAFETY: taken once, here; `self.pages` is not touched again.
            let pages = unsafe { ManuallyDrop::take(&mut self.pages) };
            // The newest dropped mapping's pages become the spare; the ones they replace
            // are unmapped once the lock is released, and pages too large to keep, or
            // dropped while another thread holds the lock, right away.
            if pages.bytes <= SPARE_MAX {
                if let Ok(mut spare) = SPARE.try_lock() {
                    let old = spare.replace(pages);
                    drop(spare);
                    drop(old);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_small_buffer_is_a_vec_of_zeros() {
        let b = Buffer::zeroed(1000);
        assert!(!b.is_mapped());
        assert_eq!(b.len(), 1000);
        assert!(b.iter().all(|&x| x == 0.0));
        assert!(Buffer::default().is_empty());
    }

    /// A large buffer reads as zeros, keeps what is written to every part of it (both
    /// ends of each huge page), clones to an equal buffer and survives a move to another
    /// thread.
    #[test]
    fn a_large_buffer_holds_what_is_written() {
        let len = 3 * HUGE_PAGE / 8 + 123;
        let mut b = Buffer::zeroed(len);
        assert_eq!(b.len(), len);
        assert!(b.iter().all(|&x| x == 0.0));
        for (i, x) in b.iter_mut().enumerate() {
            *x = i as f64;
        }
        let c = b.clone();
        let b = std::thread::spawn(move || b).join().unwrap();
        assert_eq!(&b[..], &c[..]);
        assert_eq!(b[len - 1], (len - 1) as f64);
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn on_linux_a_large_buffer_is_its_own_mapping_on_huge_page_boundaries() {
        let b = Buffer::zeroed(HUGE_PAGE / 8);
        let Storage::Mapped(m) = &b.storage else {
            panic!("a 2 MiB buffer should be mapped");
        };
        assert_eq!(m.address() % HUGE_PAGE, 0);
        assert!(!Buffer::zeroed(HUGE_PAGE / 8 - 1).is_mapped());
    }

    /// A dropped buffer's pages come back zeroed, whichever buffer takes them as the spare
    /// (other tests of this process may take it first): every buffer of the same size
    /// made after a drop reads as zeros.
    #[test]
    fn a_reused_spare_reads_as_zeros() {
        let len = 5 * HUGE_PAGE / 16;
        for round in 0..4 {
            let mut b = Buffer::zeroed(len);
            assert!(b.iter().all(|&x| x == 0.0), "round {round}");
            b.fill(f64::NAN);
            drop(b);
        }
    }
}
