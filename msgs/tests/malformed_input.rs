//! Decoding malformed input is an error, never a panic, and never allocates by a declared
//! length: a counting global allocator records the largest single allocation each decode
//! makes, which must stay within a small multiple of the input's size.
//!
//! Inputs per message type: valid encodings of arbitrary messages with 4-byte aligned windows
//! overwritten by a huge count (0xffffffff, 0x7fffffff, 0x00100000), truncations and
//! single-byte flips (at up to 256 positions each, spread over the buffer), and random buffers behind a valid header.
//!
//! The allocator is process-wide, so this file holds one test (its own binary).

#![allow(unsafe_code)] // a GlobalAlloc impl is unsafe by definition; it only forwards to System

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use swan_msgs::{RosMessage, decode, encode};

struct LargestAllocation;

static LARGEST: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call forwards to `System` with the caller's arguments unchanged; the only
// addition is an atomic maximum of the requested size.
unsafe impl GlobalAlloc for LargestAllocation {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        // SAFETY: same contract as our caller's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        // SAFETY: same contract as our caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: LargestAllocation = LargestAllocation;

/// Bound on one allocation while decoding `len` input bytes: Rust values are a few times
/// larger than their CDR form and Vec doubling adds 2x; on top, serde reserves a sequence
/// from its size hint (capped by the decoder at the remaining byte count) up to its own
/// "cautious" limit of 1 MiB. What must never happen is an allocation by a forged count.
fn allocation_bound(len: usize) -> usize {
    32 * len + 1024 * 1024
}

/// Most positions probed per valid encoding by each kind of corruption.
const MAX_PROBES: usize = 256;

struct Tally {
    inputs: usize,
    errors: usize,
}

fn check<M: RosMessage>(input: &[u8], tally: &mut Tally) {
    LARGEST.store(0, Ordering::Relaxed);
    let result = decode::<M>(input);
    let largest = LARGEST.load(Ordering::Relaxed);
    assert!(
        largest <= allocation_bound(input.len()),
        "{}: decoding {} bytes allocated {largest} bytes at once (input starts {:02x?})",
        M::type_name(),
        input.len(),
        &input[..input.len().min(32)]
    );
    tally.inputs += 1;
    tally.errors += usize::from(result.is_err());
}

fn malformed<M: RosMessage + Arbitrary>(runner: &mut TestRunner, tally: &mut Tally) {
    let strategy = any::<M>();
    for _ in 0..4 {
        let msg = strategy.new_tree(runner).expect("generates").current();
        let valid = encode(&msg);
        // Large nested messages (MarkerArray) run to kilobytes: probe at most MAX_PROBES
        // positions spread over the buffer, so the work stays linear in the message size.
        let stride = (valid.len() / MAX_PROBES).max(1);
        for len in (0..valid.len()).step_by(stride) {
            check::<M>(&valid[..len], tally);
        }
        // Lengths and counts are 4-aligned after the header, at offsets 4 + 4k.
        for at in (4..valid.len().saturating_sub(3)).step_by(4 * stride) {
            for bomb in [0xffff_ffffu32, 0x7fff_ffff, 0x0010_0000] {
                let mut bytes = valid.clone();
                bytes[at..at + 4].copy_from_slice(&bomb.to_le_bytes());
                check::<M>(&bytes, tally);
            }
        }
        for at in (0..valid.len()).step_by(stride) {
            let mut bytes = valid.clone();
            bytes[at] ^= 0xa5;
            check::<M>(&bytes, tally);
        }
    }
    let random = proptest::collection::vec(any::<u8>(), 0..512);
    for _ in 0..64 {
        let mut bytes = vec![0, 1, 0, 0];
        bytes.extend(random.new_tree(runner).expect("generates").current());
        check::<M>(&bytes, tally);
    }
}

macro_rules! all_malformed {
    ($($ty:ty),* $(,)?) => {
        fn run_all(runner: &mut TestRunner, tally: &mut Tally) {
            $(malformed::<$ty>(runner, tally);)*
        }
    };
}
swan_msgs::for_all_messages!(all_malformed);

#[test]
fn malformed_input_errors_without_panics_or_large_allocations() {
    let mut runner = TestRunner::new_with_rng(
        Config::default(),
        TestRng::from_seed(RngAlgorithm::ChaCha, &[3; 32]),
    );
    let mut tally = Tally {
        inputs: 0,
        errors: 0,
    };
    run_all(&mut runner, &mut tally);
    // Truncations alone make most inputs invalid; if almost none failed, the inputs were not
    // malformed and the test proved nothing.
    assert!(
        tally.errors * 2 > tally.inputs,
        "{} of {} inputs failed",
        tally.errors,
        tally.inputs
    );
}
