//! The CPU step allocates nothing once warm: a counting global allocator proves it.
//! Only the threads doing the step count (the test thread and the rayon pool's), so the
//! test harness's own bookkeeping on other threads cannot interfere.

use lifters::sim::vecenv::{Actions, CpuVecEnv, VecEnv, random_actions};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
static LAST_SIZE: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static COUNTED: Cell<bool> = const { Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTED.with(Cell::get) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
            LAST_SIZE.store(layout.size(), Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn a_warm_step_does_not_allocate() {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .start_handler(|_| COUNTED.with(|c| c.set(true)))
        .build()
        .unwrap();
    let s = lifters::sim::scenario::load("paper-6", 1).unwrap();
    let factories = 64;
    let mut env = CpuVecEnv::new(&s, factories).unwrap();
    let mut actions = vec![0u32; factories * s.lifters()];
    pool.install(|| {
        // Warm up: per-thread scratch buffers grow to size.
        for t in 0..20 {
            random_actions(&s, factories, t, &mut actions);
            env.step(Actions::Discrete(&actions)).unwrap();
        }
        COUNTED.with(|c| c.set(true));
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        for t in 20..120 {
            random_actions(&s, factories, t, &mut actions);
            env.step(Actions::Discrete(&actions)).unwrap();
        }
        let during = ALLOCATIONS.load(Ordering::Relaxed) - before;
        COUNTED.with(|c| c.set(false));
        assert_eq!(
            during,
            0,
            "{during} allocations in 100 warm steps, the last of {} bytes",
            LAST_SIZE.load(Ordering::Relaxed)
        );
    });
}
