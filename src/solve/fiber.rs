//! An elastic (Millard) muscle between frames: its fiber state, one frame's integration with
//! the activation held, and the tendon force as a line in that activation (the tangent from the
//! fiber's sensitivity, [`Millard::held_activation_slope`], or at equilibrium a secant), which
//! the per-frame QP takes as the muscle's force (see the module doc of `solve`).

use super::SolveError;
use crate::muscle::millard::Millard;

/// Where an elastic muscle's fiber state is when a frame is solved.
#[derive(Clone, Copy)]
pub(crate) enum Fibers<'s> {
    /// No state yet: each muscle at equilibrium with the activation tried.
    Equilibrium,
    /// At the previous frame, whose MTU lengths and speeds are given (kinematic replay: the
    /// tension at this frame follows from the activation held over the frame before).
    Previous(&'s [Fiber], &'s [(f64, f64)]),
    /// At this frame (tracking: the tension one frame ahead, along the path extrapolated with
    /// this frame's speeds, follows from the activation held over the coming frame).
    Now(&'s [f64]),
}

/// An elastic muscle's fiber state between frames, with the step its integrator proposed
/// last, the first trial step of the next frame's integrations (a stiff fiber then does not
/// relearn its small step by rejections every frame).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Fiber {
    pub length: f64,
    pub step: f64,
}

/// Tension of an elastic muscle at equilibrium with activation `a` (at least the model's
/// minimum activation). Where the equilibrium has no solution (a fiber pushed past its
/// operating range), the same muscle with a rigid tendon stands in, and `fallbacks` counts it.
fn elastic_tension(
    m: &Millard,
    rigid: &Millard,
    a: f64,
    l: f64,
    v: f64,
    fallbacks: &mut usize,
) -> Result<f64, SolveError> {
    let a = a.clamp(m.min_activation, 1.0);
    match m.equilibrium(a, l, v) {
        Ok(e) => Ok(e.tendon_force),
        Err(_) => {
            *fallbacks += 1;
            Ok(rigid.equilibrium(a, l, v)?.tendon_force)
        }
    }
}

/// Fiber length at equilibrium with activation `a` (the rigid twin where there is none).
pub(crate) fn equilibrium_fiber(
    m: &Millard,
    rigid: &Millard,
    a: f64,
    (l, v): (f64, f64),
) -> Result<f64, SolveError> {
    let act = a.max(m.min_activation);
    Ok(m.equilibrium(act, l, v)
        .or_else(|_| rigid.equilibrium(act, l, v))?
        .fiber_length)
}

/// Advances one elastic muscle over a frame with activation held at `a` (excitation equal to
/// activation, so activation dynamics are at rest), integrating the fiber state with the muscle
/// module's error-controlled integrator along the path between the two frames. Returns the new
/// fiber state and the tendon force there.
pub(crate) fn step_fiber(
    m: &Millard,
    fiber: Fiber,
    from: (f64, f64),
    to: (f64, f64),
    dt: f64,
    a: f64,
) -> Result<(Fiber, f64), SolveError> {
    use crate::muscle::millard::{MuscleState, Tolerance, drive::Sampled};
    let drive = Sampled {
        t0: 0.0,
        dt,
        mtu_length: vec![from.0, to.0],
        mtu_speed: vec![from.1, to.1],
        excitation: vec![a, a],
    };
    let mut st = MuscleState::new(0.0, a, fiber.length);
    st.step = fiber.step.min(dt);
    m.integrate_to(&mut st, dt, &drive, &Tolerance::default())?;
    // The integrator's last step may end past the frame; its continuous extension gives the
    // state at the frame itself. (With the state past the frame and the path at the frame, a
    // stiff tendon's force was off by percent of Fiso, and finite-difference slopes were noise.)
    let length = st.at(dt)[1];
    let out = m.outputs(a, length, to.0, to.1)?;
    Ok((
        Fiber {
            length,
            step: st.step,
        },
        out.tendon_force,
    ))
}

/// Where an elastic muscle's line was taken: the activation, the fiber state reached with it
/// held over the frame, and that state's sensitivity to the activation (dl/da).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Tangent {
    pub activation: f64,
    pub fiber: Fiber,
    pub sensitivity: f64,
}

impl Tangent {
    /// The fiber state for activation `a` held over the frame, to first order, if `a` is
    /// within `reach` of the linearisation point.
    pub fn advance(&self, a: f64, reach: f64) -> Option<Fiber> {
        ((a - self.activation).abs() <= reach).then_some(Fiber {
            length: self.fiber.length + self.sensitivity * (a - self.activation),
            step: self.fiber.step,
        })
    }
}

/// The line (slope, offset) of muscle `m`'s tendon force in the activation around `around`,
/// how many of its equilibria fell back to a rigid tendon, and, with a fiber state, the
/// tangent's point. With a fiber state, one integration over the frame at the activation
/// gives the force, and the fiber's sensitivity to the activation there gives the slope
/// ([`Millard::held_activation_slope`]): the tangent, exact to first order and free of the
/// integrator's error that a finite difference would divide by its width. At equilibrium
/// (the first frame), the secant through a0 +- 0.02.
pub(crate) fn elastic_line(
    mm: &Millard,
    stiff: &Millard,
    fibers: Fibers<'_>,
    m: usize,
    lengths: &[(f64, f64)],
    around: f64,
    dt: f64,
) -> Result<(f64, f64, usize, Option<Tangent>), SolveError> {
    let (l, vel) = lengths[m];
    let a0 = around.clamp(mm.min_activation, 1.0);
    let (fiber, from, to) = match fibers {
        Fibers::Previous(st, before) => (st[m], before[m], lengths[m]),
        Fibers::Now(st) => {
            let fiber = Fiber {
                length: st[m],
                step: dt,
            };
            (fiber, lengths[m], (l + vel * dt, vel))
        }
        Fibers::Equilibrium => {
            let h = 0.02;
            let (lo, hi) = ((a0 - h).max(mm.min_activation), (a0 + h).min(1.0));
            let mut fallbacks = 0;
            let tl = elastic_tension(mm, stiff, lo, l, vel, &mut fallbacks)?;
            let th = elastic_tension(mm, stiff, hi, l, vel, &mut fallbacks)?;
            let slope = ((th - tl) / (hi - lo)).max(0.0);
            return Ok((slope, tl - slope * lo, fallbacks, None));
        }
    };
    let (end, t0) = step_fiber(mm, fiber, from, to, dt, a0)?;
    let (slope, sensitivity) = mm.held_activation_slope(a0, end.length, to.0, to.1, dt)?;
    let slope = slope.max(0.0);
    let tangent = Tangent {
        activation: a0,
        fiber: end,
        sensitivity,
    };
    Ok((slope, t0 - slope * a0, 0, Some(tangent)))
}
