//! Stability rules and the support graph they need.
//!
//! For `support-polygon`, every placed box keeps a node: its own mass (uniform density, so its
//! volume), the load resting on it (mass and first moments), the boxes it rests on (contact patch
//! area and centroid) and its support polygon (the convex hull of its contact patches, shrunk 10%
//! towards the hull's centroid). A new parcel's mass is split among the boxes under it in
//! proportion to contact area, applied at each patch's centroid; each of those boxes must keep its
//! combined centre of mass (own + everything resting on it) inside its own support polygon, and
//! passes the increment on to the boxes under it in the same way, down to the floor.

use std::ops::Range;

use nalgebra::{Point2, Vector2};

use super::geometry::{HullScratch, Polygon, Rect, convex_contains, support_polygon_into};
use super::placement::PlacedBox;

/// The share of a support polygon removed towards its centroid (PCT Setting 1 uses 10%).
pub const HULL_SHRINK: f64 = 0.1;

#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Contact {
    pub below: u32,
    pub patch: Rect,
}

#[derive(Clone, Debug, PartialEq)]
pub(crate) struct SupportNode {
    pub own_mass: f64,
    pub centre: Point2<f64>,
    pub load_mass: f64,
    /// First moments of the load about the origin (Σ mass · position).
    pub load_moment: Vector2<f64>,
    pub contacts: Range<u32>,
    pub contact_area: f64,
    /// Support polygon; empty when the box stands on the floor.
    pub hull: Range<u32>,
}

/// The support graph of a bin: one node per placed box, in placement order.
#[derive(Debug, Default, PartialEq)]
pub(crate) struct SupportGraph {
    nodes: Vec<SupportNode>,
    contacts: Vec<Contact>,
    hull_points: Vec<Point2<f64>>,
}

/// A copy with room to grow (see [`super::roomy`]).
impl Clone for SupportGraph {
    fn clone(&self) -> Self {
        SupportGraph {
            nodes: super::roomy(&self.nodes),
            contacts: super::roomy(&self.contacts),
            hull_points: super::roomy(&self.hull_points),
        }
    }
}

/// A load increment on one box: mass and its first moments about the origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct LoadDelta {
    pub node: u32,
    pub mass: f64,
    pub moment: Vector2<f64>,
}

/// Boxes whose top is at `z` and that overlap `footprint`, with the overlap as contact patch.
pub(crate) fn contacts_under(boxes: &[PlacedBox], footprint: Rect, z: u16, out: &mut Vec<Contact>) {
    let at_z = (0..boxes.len() as u32).filter(|&i| boxes[i as usize].top() == z);
    contacts_among(boxes, at_z, footprint, z, out);
}

/// The index [`contacts_at`] reads: each box's `(top << 32) | index`, sorted.
pub(crate) fn index_tops(boxes: &[PlacedBox], out: &mut Vec<u64>) {
    out.clear();
    out.extend(
        boxes
            .iter()
            .enumerate()
            .map(|(i, b)| ((b.top() as u64) << 32) | i as u64),
    );
    out.sort_unstable();
}

/// [`contacts_under`] through `by_top` (from [`index_tops`]): the same contacts in the same order
/// (by index), reading only the boxes whose top is `z`.
pub(crate) fn contacts_at(
    boxes: &[PlacedBox],
    by_top: &[u64],
    footprint: Rect,
    z: u16,
    out: &mut Vec<Contact>,
) {
    let from = by_top.partition_point(|&k| k < (z as u64) << 32);
    let at_z = by_top[from..]
        .iter()
        .take_while(|&&k| k >> 32 == z as u64)
        .map(|&k| k as u32);
    contacts_among(boxes, at_z, footprint, z, out);
}

/// The contacts of a box over `footprint` at `z` with `at_z`, boxes whose top is `z`, in order.
fn contacts_among(
    boxes: &[PlacedBox],
    at_z: impl Iterator<Item = u32>,
    footprint: Rect,
    z: u16,
    out: &mut Vec<Contact>,
) {
    out.clear();
    if z == 0 {
        return;
    }
    for below in at_z {
        let patch = boxes[below as usize].footprint().intersect(&footprint);
        if !patch.is_empty() {
            out.push(Contact { below, patch });
        }
    }
}

fn patch_moment(mass: f64, patch: &Rect) -> Vector2<f64> {
    patch.centre().coords * mass
}

impl SupportGraph {
    fn hull_contains(&self, node: &SupportNode, q: &Point2<f64>) -> bool {
        convex_contains(
            &self.hull_points[node.hull.start as usize..node.hull.end as usize],
            q,
        )
    }

    /// Checks the support-polygon rule for a new box of `mass` over `footprint`, resting on
    /// `contacts`: fills `hull` with the box's own support polygon and `deltas` with the load
    /// increments to commit, and says whether everything stays up.
    #[allow(clippy::too_many_arguments)]
    pub fn check(
        &self,
        boxes: &[PlacedBox],
        footprint: Rect,
        mass: f64,
        contacts: &[Contact],
        hull: &mut Polygon,
        hull_scratch: &mut HullScratch,
        deltas: &mut Vec<LoadDelta>,
        pending: &mut Vec<LoadDelta>,
    ) -> bool {
        deltas.clear();
        hull.points.clear();
        if contacts.is_empty() {
            return true; // on the floor
        }
        support_polygon_into(
            contacts.iter().map(|c| c.patch),
            HULL_SHRINK,
            hull_scratch,
            hull,
        );
        if !hull.contains(footprint.centre()) {
            return false;
        }
        let total: f64 = contacts.iter().map(|c| c.patch.area() as f64).sum();
        pending.clear();
        pending.extend(contacts.iter().map(|c| {
            let m = mass * c.patch.area() as f64 / total;
            LoadDelta {
                node: c.below,
                mass: m,
                moment: patch_moment(m, &c.patch),
            }
        }));
        // Boxes higher up pass their load down first, so take the highest pending box each time.
        while !pending.is_empty() {
            let (pos, _) = pending
                .iter()
                .enumerate()
                .max_by_key(|(_, d)| (boxes[d.node as usize].top(), d.node))
                .expect("pending is not empty");
            let idx = pending[pos].node;
            let mut d = LoadDelta {
                node: idx,
                mass: 0.0,
                moment: Vector2::zeros(),
            };
            pending.retain(|p| {
                if p.node == idx {
                    d.mass += p.mass;
                    d.moment += p.moment;
                    false
                } else {
                    true
                }
            });
            let node = &self.nodes[idx as usize];
            deltas.push(d);
            if node.contacts.is_empty() {
                continue; // on the floor
            }
            let m = node.own_mass + node.load_mass + d.mass;
            let com = Point2::from(
                (node.centre.coords * node.own_mass + node.load_moment + d.moment) / m,
            );
            if !self.hull_contains(node, &com) {
                return false;
            }
            for c in &self.contacts[node.contacts.start as usize..node.contacts.end as usize] {
                let share = d.mass * c.patch.area() as f64 / node.contact_area;
                pending.push(LoadDelta {
                    node: c.below,
                    mass: share,
                    moment: patch_moment(share, &c.patch),
                });
            }
        }
        true
    }

    /// Adds the node of a newly placed box and commits the load it passes down.
    /// `hull` and `deltas` are what [`SupportGraph::check`] gave for this box.
    pub fn push(
        &mut self,
        placed: &PlacedBox,
        contacts: &[Contact],
        hull: &Polygon,
        deltas: &[LoadDelta],
    ) {
        let fp = placed.footprint();
        let c0 = self.contacts.len() as u32;
        self.contacts.extend_from_slice(contacts);
        let h0 = self.hull_points.len() as u32;
        self.hull_points.extend_from_slice(&hull.points);
        self.nodes.push(SupportNode {
            own_mass: placed.volume() as f64,
            centre: fp.centre(),
            load_mass: 0.0,
            load_moment: Vector2::zeros(),
            contacts: c0..self.contacts.len() as u32,
            contact_area: contacts.iter().map(|c| c.patch.area() as f64).sum(),
            hull: h0..self.hull_points.len() as u32,
        });
        for d in deltas {
            let n = &mut self.nodes[d.node as usize];
            n.load_mass += d.mass;
            n.load_moment += d.moment;
        }
    }
}

/// Zhao et al. (AAAI 2021) as implemented: with `supported` cells at the landing height out of
/// `area`, and `corners` of the 4 footprint corner cells at that height.
pub(crate) fn area_corners_stable(supported: u32, area: u32, corners: u32) -> bool {
    let share = supported as f64 / area as f64;
    share > 0.95 || (corners == 3 && share > 0.85) || (corners == 4 && share > 0.5)
}
