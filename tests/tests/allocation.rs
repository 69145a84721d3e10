//! The generic evaluator allocates nothing after construction (a counting allocator
//! watches every `pose` and `pose_with_jacobian` call). Only the test's own thread is
//! counted: the harness's threads may allocate at any time.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use ritz::nalgebra::{Matrix3, Vector3};
use ritz::reference::generic::GenericEvaluator;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Whether this thread's allocations are counted (const-initialised: reading it
    /// never allocates).
    static COUNTED: Cell<bool> = const { Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTED.try_with(Cell::get).unwrap_or(false) {
            ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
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
fn generic_evaluator_is_allocation_free_after_setup() {
    let model = ritz_catalogue::model("spatial").expect("spatial is in the catalogue");
    let n = model.coordinates.len();
    let q: Vec<f64> = (0..n).map(|i| 0.1 * (i as f64 + 1.0).sin()).collect();
    let mut d_rotation = vec![Matrix3::zeros(); n];
    let mut d_displacement = vec![Vector3::zeros(); n];
    for order in [1, 6, 64] {
        let mut generic = GenericEvaluator::new(model.coordinates, order).expect("in range");
        COUNTED.with(|c| c.set(true));
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        let mut sum = 0.0;
        for k in 0..10 {
            let xi = k as f64 / 9.0;
            sum += generic.pose(xi, &q).displacement.x;
            sum += generic
                .pose_with_jacobian(xi, &q, &mut d_rotation, &mut d_displacement)
                .rotation[(0, 1)];
        }
        let after = ALLOCATIONS.load(Ordering::SeqCst);
        COUNTED.with(|c| c.set(false));
        assert!(sum.is_finite());
        assert_eq!(
            after - before,
            0,
            "order {order}: {} allocations in 20 calls",
            after - before
        );
    }
}
