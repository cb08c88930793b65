//! fmi2DoStep, fmi2Get* and fmi2Set* allocate nothing, in either FMU: a closed loop of the two
//! through the layer's own functions (the bodies of the C symbols), under a global allocator that
//! counts the allocations of this thread. Instantiation, initialisation and the logging of
//! errors may allocate; the calls a master makes every step may not.
//!
//! It links the layer as a Rust library (not the packaged .so, whose allocator this test could
//! not see), so it runs without `cargo xtask package`.

use clutch_fmu::fmi2::*;
use clutch_fmu::generated::{actuator, controller};
use clutch_fmu::layer;
use clutch_fmu::models::{actuator::Actuator, controller::Controller};
use clutch_fmu::vars::Var;
#[path = "support/layer_host.rs"]
mod layer_host;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        System.realloc(ptr, layout, new_size)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

/// The C logger is variadic; the layer always calls it as (env, name, status, category, "%s",
/// text), which on x86_64 SysV passes like these six fixed arguments (as in tests/common).
#[test]
fn do_step_get_and_set_allocate_nothing() {
    let vr = |m: &'static clutch_fmu::vars::VarMeta| m.vr;
    let c_pos_ref = vr(controller::Real::position_ref.meta());
    let c_pos = vr(controller::Real::position.meta());
    let c_pres = vr(controller::Real::pressure.meta());
    let c_valves = [vr(controller::Boolean::valve_supply.meta()), vr(controller::Boolean::valve_exhaust.meta())];
    let a_valves = [vr(actuator::Boolean::valve_supply.meta()), vr(actuator::Boolean::valve_exhaust.meta())];
    let a_out = [vr(actuator::Real::position.meta()), vr(actuator::Real::pressure.meta())];
    let c_outs = [vr(controller::Real::flow_cmd.meta()), vr(controller::Real::V1.meta()), vr(controller::Real::x3_est.meta())];
    unsafe {
        let ctrl = layer_host::initialised::<Controller>(controller::GUID);
        let act = layer_host::initialised::<Actuator>(actuator::GUID);
        let (mut per_call, mut steps, mut switches) = (0u64, 0u64, 0u64);
        let mut last = [0; 2];
        let h = 1e-3;
        for k in 0..3000u32 {
            let t = f64::from(k) * h;
            let x_ref = if t < 0.1 { 0.006 } else if t < 0.8 { 0.024 } else if t < 1.3 { 0.016 } else if t < 2.3 { 0.016 - 0.008 * (t - 1.3) } else { 0.006 };
            let before = allocations();
            let mut y = [0.0; 2];
            assert_eq!(layer::get_real::<Actuator>(act, a_out.as_ptr(), 2, y.as_mut_ptr()), fmi2Status::OK);
            let inputs = [x_ref, y[0], y[1]];
            assert_eq!(layer::set_real::<Controller>(ctrl, [c_pos_ref, c_pos, c_pres].as_ptr(), 3, inputs.as_ptr()), fmi2Status::OK);
            assert_eq!(layer::do_step::<Controller>(ctrl, t, h, 1), fmi2Status::OK);
            let mut valves = [0; 2];
            assert_eq!(layer::get_boolean::<Controller>(ctrl, c_valves.as_ptr(), 2, valves.as_mut_ptr()), fmi2Status::OK);
            let mut outs = [0.0; 3];
            assert_eq!(layer::get_real::<Controller>(ctrl, c_outs.as_ptr(), 3, outs.as_mut_ptr()), fmi2Status::OK);
            let mut mode = 0;
            let c_mode = vr(controller::Integer::mode.meta());
            assert_eq!(layer::get_integer::<Controller>(ctrl, &c_mode, 1, &mut mode), fmi2Status::OK);
            assert_eq!(layer::set_boolean::<Actuator>(act, a_valves.as_ptr(), 2, valves.as_ptr()), fmi2Status::OK);
            assert_eq!(layer::do_step::<Actuator>(act, t, h, 1), fmi2Status::OK);
            per_call += allocations() - before;
            steps += 1;
            switches += u64::from(valves != last);
            last = valves;
        }
        println!("{steps} closed-loop steps (8 get/set/doStep calls each, {switches} valve changes): {per_call} allocations");
        assert!(switches > 20, "the loop must move the valves");
        assert_eq!(per_call, 0);
        // The check can fail: an error message is a String.
        let before = allocations();
        let bad = 9999;
        let mut v = 0.0;
        assert_eq!(layer::get_real::<Actuator>(act, &bad, 1, &mut v), fmi2Status::Error);
        assert!(allocations() > before, "the counter must see the layer's allocations");
        layer::free_instance::<Controller>(ctrl);
        layer::free_instance::<Actuator>(act);
    }
}
