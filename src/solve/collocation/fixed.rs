//! Muscles of the elastic NLP whose fiber has no state of its own, so that their tension is
//! affine in activation at each node, as a rigid muscle's:
//! - a rigid tendon (OpenSim's `ignore_tendon_compliance`, and every MJCF muscle whose
//!   normalisation gives no positive tendon slack length): Millard's rigid-tendon branch,
//!   F_iso (a f_L f_V + f_PE + beta v~) cos(phi) at the path's fiber length and speed;
//! - at a node where the tendon must be slack (the path shorter than the tendon slack length
//!   plus the shortest fiber, as the locked trunk leaves some abdominal fascicles, or
//!   Gait10dof18musc's gluteus maximus at hip extension): Millard's fiber shortens there until
//!   OpenSim clamps it at its minimum length, where the equilibrium no longer holds, a
//!   complementarity that a smooth NLP cannot pose. At such a node the muscle has no
//!   tension, as OpenSim's clamp leaves it, and its fiber holds still (at least at its minimum
//!   length, where the neighbouring nodes' dynamics bring it; OpenSim's is at the minimum); at
//!   its other nodes its fiber keeps its state and equilibrium. The report names these muscles.

use super::curves::Curves;
use super::problem::Node;
use crate::muscle::millard::Millard;

/// A muscle's tension at one node as slope * a + offset (N), with its normalised fiber length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    pub slope: f64,
    pub offset: f64,
    pub fiber: f64,
    /// A slack node's clamp (or a muscle force-free over the whole motion): the fiber holds
    /// still (v~ = 0) at whatever length it came to, in place of a fixed length (see
    /// `Trajectory::elastic_at`); `fiber` is only its start.
    pub held: bool,
}

/// Whether muscle `m`'s tendon is necessarily slack at an MTU length: even the shortest fiber
/// (of the muscle class `curves`) leaves the tendon shorter than its slack length.
fn must_be_slack(m: &Millard, curves: Curves, mtu_length: f64) -> bool {
    mtu_length < m.params.tendon_slack_length + curves.min_fiber_length_along_tendon(m)
}

/// Millard's rigid-tendon tension as a line in activation, at a path length and speed.
fn rigid_tendon_line(m: &Millard, mtu_length: f64, mtu_speed: f64) -> Line {
    let force = |a: f64| {
        m.equilibrium(a, mtu_length, mtu_speed)
            .map(|e| e.tendon_force)
            .unwrap_or(0.0)
    };
    let (full, half) = (force(1.0), force(0.5));
    let slope = 2.0 * (full - half);
    Line {
        slope,
        offset: full - slope,
        fiber: rigid_fiber_length(m, mtu_length),
        held: false,
    }
}

/// How a muscle whose tendon must be slack somewhere is posed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Slack {
    /// OpenSim's clamp at the slack nodes only; the fiber keeps its state elsewhere.
    AtNodes,
    /// No force over the whole motion: the fallback where IPOPT cannot converge with the
    /// clamp's complementarity at a few nodes (MM240-2D's LTpT_R12 fascicles, slack over a
    /// quarter of the walk's cycle).
    WholeMotion,
}

/// Sets each node's `millard_line` for the elastic muscles `ms` of class `curves`, and returns
/// the names of the muscles whose tendon is slack (their fiber clamped) at some node. A
/// rigid-tendon muscle keeps Millard's rigid-tendon line whatever the class.
pub fn set_lines(
    ms: &[Millard],
    curves: Curves,
    nodes: &mut [Node],
    slack_as: Slack,
) -> Vec<String> {
    let mut slack = Vec::new();
    for (m, mus) in ms.iter().enumerate() {
        let rigid = mus.params.ignore_tendon_compliance;
        let slack_at = |n: &Node| must_be_slack(mus, curves, n.mtu_length[m]);
        let somewhere = !rigid && nodes.iter().any(slack_at);
        if somewhere {
            slack.push(mus.name().to_owned());
        }
        let whole = somewhere && slack_as == Slack::WholeMotion;
        for node in nodes.iter_mut() {
            node.millard_line[m] = if rigid {
                Some(rigid_tendon_line(
                    mus,
                    node.mtu_length[m],
                    node.mtu_velocity[m],
                ))
            } else if whole || slack_at(node) {
                Some(Line {
                    slope: 0.0,
                    offset: 0.0,
                    fiber: curves.min_fiber_length(mus) / mus.params.optimal_fiber_length,
                    held: true,
                })
            } else {
                None
            };
        }
    }
    slack
}

/// Upper bound of the normalised fiber length: loose, so that no bound decides where a
/// long-operating fiber sits (it would force the tendon to stretch instead).
pub const MAX_NORM_FIBER: f64 = 4.0;

/// The normalised fiber length with the tendon at its slack length.
pub fn rigid_fiber_length(m: &Millard, mtu_length: f64) -> f64 {
    let p = &m.params;
    let along = (mtu_length - p.tendon_slack_length).max(m.min_fiber_length_along_tendon);
    let h = m.pennation.height;
    let l = (along * along + h * h).sqrt() / p.optimal_fiber_length;
    l.clamp(m.min_fiber_length / p.optimal_fiber_length, MAX_NORM_FIBER)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::muscle::millard::MillardParams;

    #[test]
    fn rigid_tendon_line_is_fiso_fal_fv_plus_passive_by_hand() {
        let mut p = MillardParams::new("m", 1000.0, 0.1, 0.2, 0.0);
        p.ignore_tendon_compliance = true;
        let m = Millard::new(p).unwrap();
        // l_MTU = l_ts + 1.2 lopt, isometric: fiber at 1.2 lopt, unpennated.
        let line = rigid_tendon_line(&m, 0.32, 0.0);
        let (fal, fpe) = (
            m.curves.active_force_length.value(1.2),
            m.curves.fiber_force_length.value(1.2),
        );
        let fv = m.curves.force_velocity.value(0.0);
        assert!((line.slope - 1000.0 * fal * fv).abs() < 1e-6, "{line:?}");
        assert!((line.offset - 1000.0 * fpe).abs() < 1e-6, "{line:?}");
        assert!((line.fiber - 1.2).abs() < 1e-12);
    }

    #[test]
    fn slack_only_where_the_shortest_fiber_leaves_the_tendon_slack() {
        let m = Millard::new(MillardParams::new("m", 1000.0, 0.1, 0.2, 0.0)).unwrap();
        let edge = 0.2 + m.min_fiber_length_along_tendon;
        assert!(must_be_slack(&m, Curves::Millard2012, edge - 1e-6));
        assert!(!must_be_slack(&m, Curves::Millard2012, edge + 1e-6));
        // DeGrooteFregly2016's shortest fiber, 0.2 l_opt, unpennated.
        assert!(must_be_slack(&m, Curves::DeGrooteFregly2016, 0.22 - 1e-6));
        assert!(!must_be_slack(&m, Curves::DeGrooteFregly2016, 0.22 + 1e-6));
    }

    #[test]
    fn a_slack_muscle_is_clamped_at_its_slack_nodes_or_force_free_throughout() {
        let m = Millard::new(MillardParams::new("m", 1000.0, 0.1, 0.2, 0.0)).unwrap();
        let edge = 0.2 + m.min_fiber_length_along_tendon;
        // Synthetic three-node motion: slack at the middle node only.
        let mut nodes: Vec<Node> = [edge + 0.05, edge - 0.01, edge + 0.05]
            .iter()
            .map(|&l| Node {
                mtu_length: vec![l],
                mtu_velocity: vec![0.0],
                millard_line: vec![None],
                ..Node::default()
            })
            .collect();
        let ms = [m];
        assert_eq!(
            set_lines(&ms, Curves::Millard2012, &mut nodes, Slack::AtNodes),
            ["m"]
        );
        let clamp = Line {
            slope: 0.0,
            offset: 0.0,
            fiber: ms[0].min_fiber_length / 0.1,
            held: true,
        };
        let lines: Vec<_> = nodes.iter().map(|n| n.millard_line[0]).collect();
        assert_eq!(lines, [None, Some(clamp), None]);
        set_lines(&ms, Curves::Millard2012, &mut nodes, Slack::WholeMotion);
        assert!(nodes.iter().all(|n| n.millard_line[0] == Some(clamp)));
    }
}
