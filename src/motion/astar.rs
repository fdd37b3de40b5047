//! A* over a visibility graph (thesis A.5). Every obstacle contributes six
//! nodes on a circle around it, kept only inside the field and outside the
//! other obstacles' circles; edges are straight lines that touch no circle,
//! and both g and h are Euclidean distances.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use crate::geom::V2;
use crate::field::{ROBOT_SIZE_MM, MIROSOT};

/// A region the path must not enter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Circle {
    pub centre: V2,
    pub radius: f64,
}

fn segment_hits(a: V2, b: V2, c: &Circle) -> bool {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 { ((c.centre - a).dot(&ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (a + ab * t - c.centre).norm() < c.radius - 1e-6
}

fn visible(a: V2, b: V2, circles: &[Circle], skip: impl Fn(usize) -> bool) -> bool {
    circles.iter().enumerate().all(|(i, c)| skip(i) || !segment_hits(a, b, c))
}

#[derive(PartialEq)]
struct Open {
    f: f64,
    node: usize,
}
impl Eq for Open {}
impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        // Min-heap on f; ties by node index, so the search is deterministic.
        other.f.total_cmp(&self.f).then_with(|| other.node.cmp(&self.node))
    }
}
impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// The shortest path from `start` to `goal` around `circles`, both ends
/// included, or `None` when there is none. Circles that contain the start or
/// the goal are ignored for edges touching that end, so a robot that already
/// touches another can still leave.
pub fn shortest_path(start: V2, goal: V2, circles: &[Circle], node_radius_mm: f64) -> Option<Vec<V2>> {
    let margin = ROBOT_SIZE_MM / 2.0;
    let inside = |p: V2| p.x.abs() <= MIROSOT.half_length_mm() - margin && p.y.abs() <= MIROSOT.half_width_mm() - margin;
    let containing = |p: V2| -> Vec<usize> {
        circles.iter().enumerate().filter(|(_, c)| (p - c.centre).norm() < c.radius).map(|(i, _)| i).collect()
    };
    let start_skip = containing(start);
    let goal_skip = containing(goal);

    // Node 0 is the start, node 1 the goal, then six per circle.
    // The six directions, worked out once per search rather than once per
    // circle (the same values, so the same paths).
    let directions: [V2; 6] = std::array::from_fn(|k| {
        let a = std::f64::consts::PI / 3.0 * k as f64 + std::f64::consts::PI / 6.0;
        V2::new(a.cos(), a.sin())
    });
    let mut nodes = Vec::with_capacity(2 + 6 * circles.len());
    nodes.extend([start, goal]);
    for c in circles {
        for d in &directions {
            let p = c.centre + d * node_radius_mm;
            if inside(p) && circles.iter().all(|o| (p - o.centre).norm() >= o.radius) {
                nodes.push(p);
            }
        }
    }
    // The circles an edge from node i to node j may cross: those around
    // the start or the goal, when the edge touches that end.
    let skipped = |i: usize, j: usize, circle: usize| -> bool {
        ((i == 0 || j == 0) && start_skip.contains(&circle)) || ((i == 1 || j == 1) && goal_skip.contains(&circle))
    };
    let n = nodes.len();
    let mut g = vec![f64::INFINITY; n];
    let mut came_from = vec![usize::MAX; n];
    let mut closed = vec![false; n];
    let mut open = BinaryHeap::new();
    g[0] = 0.0;
    open.push(Open { f: (goal - start).norm(), node: 0 });
    while let Some(Open { node, .. }) = open.pop() {
        if closed[node] {
            continue;
        }
        if node == 1 {
            let mut path = vec![nodes[1]];
            let mut at = 1;
            while at != 0 {
                at = came_from[at];
                path.push(nodes[at]);
            }
            path.reverse();
            return Some(path);
        }
        closed[node] = true;
        for next in 1..n {
            if closed[next] || next == node {
                continue;
            }
            let cost = g[node] + (nodes[next] - nodes[node]).norm();
            if cost < g[next] && visible(nodes[node], nodes[next], circles, |c| skipped(node, next, c)) {
                g[next] = cost;
                came_from[next] = node;
                open.push(Open { f: cost + (goal - nodes[next]).norm(), node: next });
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_free_line_is_one_edge() {
        let p = shortest_path(V2::new(-500.0, 0.0), V2::new(500.0, 0.0), &[], 100.0).unwrap();
        assert_eq!(p.len(), 2);
    }

    #[test]
    fn goes_around_a_single_circle_and_stays_clear() {
        let c = Circle { centre: V2::new(0.0, 0.0), radius: 100.0 };
        let p = shortest_path(V2::new(-500.0, 0.0), V2::new(500.0, 0.0), &[c], 100.0 / (std::f64::consts::PI / 6.0).cos() + 1.0).unwrap();
        assert!(p.len() >= 3);
        for w in p.windows(2) {
            assert!(!segment_hits(w[0], w[1], &c));
        }
        let len: f64 = p.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        assert!(len < 1000.0 + 120.0, "detour {len}");
    }

    #[test]
    fn a_walled_in_goal_has_no_path() {
        // Goal inside a ring of circles that overlap.
        let ring: Vec<Circle> = (0..12)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 12.0;
                Circle { centre: V2::new(300.0 * a.cos(), 300.0 * a.sin()), radius: 100.0 }
            })
            .collect();
        assert!(shortest_path(V2::new(-800.0, 0.0), V2::new(0.0, 0.0), &ring, 120.0).is_none());
    }
}
