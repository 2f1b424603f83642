//! Self-contact sites and the shape class of a rod state (docs/method.md §7).

use super::helix::{fit_helix, HelixFit};
use glam::DVec3;
use std::fmt;

/// A cluster of close point pairs far apart along the rod (as JSON in run
/// summaries, sweep records and `ibrod inspect --json`: `first`, `second`,
/// `distance`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ContactSite {
    /// Point index on the first strand (the smaller index).
    pub first: usize,
    /// Point index on the second strand.
    pub second: usize,
    /// Smallest distance in the cluster, cm.
    pub distance: f64,
}

/// Self-contact: pairs `(i, j)` with `|i - j| ds > 4c` and `|X_i - X_j| < 2c`,
/// grouped into sites by single linkage in index space (pairs within a few
/// indices of each other belong to one site).
pub fn contact_sites(positions: &[DVec3], spacing: f64, kernel_width: f64) -> Vec<ContactSite> {
    contact_sites_with(positions, spacing, kernel_width, false)
}

/// [`contact_sites`] of a closed rod: the arc distance between points `i < j`
/// is the periodic one, `min(j - i, M - (j - i)) ds`, so points on either
/// side of the closing segment are neighbours, not a contact.
pub fn contact_sites_closed(
    positions: &[DVec3],
    spacing: f64,
    kernel_width: f64,
) -> Vec<ContactSite> {
    contact_sites_with(positions, spacing, kernel_width, true)
}

/// [`contact_sites_closed`] or [`contact_sites`], as `rod` is closed or open.
pub fn rod_contact_sites(rod: &crate::rod::Rod, kernel_width: f64) -> Vec<ContactSite> {
    contact_sites_with(&rod.positions, rod.spacing, kernel_width, rod.closed)
}

fn contact_sites_with(
    positions: &[DVec3],
    spacing: f64,
    kernel_width: f64,
    closed: bool,
) -> Vec<ContactSite> {
    let m = positions.len();
    let min_sep = (4.0 * kernel_width / spacing).floor() as usize + 1;
    let reach = 2.0 * kernel_width;
    let mut pairs = Vec::new();
    for i in 0..m {
        for j in (i + min_sep)..m {
            if closed && m - (j - i) < min_sep {
                continue;
            }
            let d = (positions[i] - positions[j]).length();
            if d < reach {
                pairs.push((i, j, d));
            }
        }
    }
    // Single-linkage clustering of the pairs in (i, j) index space.
    let link = min_sep.max(3);
    let mut label: Vec<usize> = (0..pairs.len()).collect();
    fn root(label: &mut [usize], mut a: usize) -> usize {
        while label[a] != a {
            label[a] = label[label[a]];
            a = label[a];
        }
        a
    }
    for a in 0..pairs.len() {
        for b in (a + 1)..pairs.len() {
            let (ia, ja, _) = pairs[a];
            let (ib, jb, _) = pairs[b];
            if ia.abs_diff(ib) <= link && ja.abs_diff(jb) <= link {
                let (ra, rb) = (root(&mut label, a), root(&mut label, b));
                label[ra.max(rb)] = ra.min(rb);
            }
        }
    }
    let mut sites: Vec<(usize, ContactSite)> = Vec::new();
    for (a, &(i, j, d)) in pairs.iter().enumerate() {
        let r = root(&mut label, a);
        match sites.iter_mut().find(|(l, _)| *l == r) {
            Some((_, s)) if d < s.distance => {
                *s = ContactSite {
                    first: i,
                    second: j,
                    distance: d,
                }
            }
            Some(_) => {}
            None => sites.push((
                r,
                ContactSite {
                    first: i,
                    second: j,
                    distance: d,
                },
            )),
        }
    }
    let mut out: Vec<ContactSite> = sites.into_iter().map(|(_, s)| s).collect();
    out.sort_by_key(|s| (s.first, s.second));
    out
}

/// The classes of equilibrium shape the paper distinguishes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    /// Curvature below the threshold everywhere.
    Straight,
    /// Curved, no contact, (near) planar.
    Ring,
    /// Curved, no contact, non-planar.
    Helix,
    /// One contact site.
    Loop,
    /// Two or more contact sites, nested along the rod (an interwound braid).
    Plectoneme,
    /// Two or more contact sites of which some are not nested with the others.
    LoopPlectoneme,
}

impl Shape {
    /// The lowercase name used in summaries and files.
    pub fn name(&self) -> &'static str {
        match self {
            Shape::Straight => "straight",
            Shape::Ring => "ring",
            Shape::Helix => "helix",
            Shape::Loop => "loop",
            Shape::Plectoneme => "plectoneme",
            Shape::LoopPlectoneme => "loop+plectoneme",
        }
    }

    /// True for the buckled classes (self-contact).
    pub fn is_buckled(&self) -> bool {
        matches!(
            self,
            Shape::Loop | Shape::Plectoneme | Shape::LoopPlectoneme
        )
    }
}

impl fmt::Display for Shape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Mean curvature (1/cm) below which a rod counts as straight.
pub const STRAIGHT_CURVATURE: f64 = 0.05;

/// Classifies a state from its contact sites, its mean curvature and a helix
/// fit. A centerline that a circle fits well (misfit < 5 %) with no rise
/// (|p| < 0.05 r) is a ring even where its strands touch (a closed or
/// multi-covered ring); otherwise contacts decide loop / plectoneme, the mean
/// curvature separates straight from curved, and the fitted pitch separates
/// ring from helix.
pub fn classify(positions: &[DVec3], sites: &[ContactSite], mean_curvature: f64) -> Shape {
    classify_fitted(sites, mean_curvature, curved_fit(positions, mean_curvature))
}

/// The helix fit [`classify`] uses: none for a straight state.
fn curved_fit(positions: &[DVec3], mean_curvature: f64) -> Option<HelixFit> {
    if mean_curvature >= STRAIGHT_CURVATURE {
        fit_helix(positions)
    } else {
        None
    }
}

/// [`classify`] with the state's helix fit already made.
fn classify_fitted(sites: &[ContactSite], mean_curvature: f64, fit: Option<HelixFit>) -> Shape {
    let planar_circle =
        fit.is_some_and(|f| f.misfit < 0.05 && f.rise_per_radian.abs() < 0.05 * f.radius);
    if planar_circle {
        return Shape::Ring;
    }
    match sites.len() {
        0 => {}
        1 => return Shape::Loop,
        _ => {
            // Nested: every site lies inside the span of the widest one.
            let outer = sites
                .iter()
                .max_by(|a, b| (a.second - a.first).cmp(&(b.second - b.first)))
                .expect("non-empty");
            let nested = sites
                .iter()
                .all(|s| s.first >= outer.first && s.second <= outer.second);
            return if nested {
                Shape::Plectoneme
            } else {
                Shape::LoopPlectoneme
            };
        }
    }
    if mean_curvature < STRAIGHT_CURVATURE {
        return Shape::Straight;
    }
    match fit {
        Some(f) if f.rise_per_radian.abs() < 0.05 * f.radius => Shape::Ring,
        _ => Shape::Helix,
    }
}

/// Mean curvature `⟨√(Ω1² + Ω2²)⟩` over the segments' strains, 1/cm (0 for
/// none).
pub fn mean_curvature(strains: &[DVec3]) -> f64 {
    strains
        .iter()
        .map(|o| (o.x * o.x + o.y * o.y).sqrt())
        .sum::<f64>()
        / strains.len().max(1) as f64
}

/// The shape of one rod state: the description that a run's summary, a
/// rendered frame's caption and `ibrod inspect` share, so that the three
/// never disagree about what a state is.
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeReport {
    /// Self-contact sites ([`contact_sites`], periodic for a closed rod).
    pub contacts: Vec<ContactSite>,
    /// [`mean_curvature`] of the strains, 1/cm.
    pub mean_curvature: f64,
    /// The class ([`classify`]).
    pub shape: Shape,
    /// The helix fit when the class is a helix or a ring.
    pub helix: Option<HelixFit>,
}

/// [`ShapeReport`] of the state with centerline `positions` and segment
/// strains `strains`, point spacing `spacing` and kernel width
/// `kernel_width` (cm), open or `closed`.
pub fn shape_report(
    positions: &[DVec3],
    strains: &[DVec3],
    spacing: f64,
    kernel_width: f64,
    closed: bool,
) -> ShapeReport {
    let contacts = contact_sites_with(positions, spacing, kernel_width, closed);
    let mean_curvature = mean_curvature(strains);
    let fit = curved_fit(positions, mean_curvature);
    let shape = classify_fitted(&contacts, mean_curvature, fit);
    ShapeReport {
        contacts,
        mean_curvature,
        shape,
        helix: fit.filter(|_| matches!(shape, Shape::Helix | Shape::Ring)),
    }
}

impl ShapeReport {
    /// One line: the class and its contact sites, e.g. `loop (1 contact
    /// site at points 31-68)`.
    pub fn describe(&self) -> String {
        describe_shape(self.shape, &self.contacts)
    }
}

/// [`ShapeReport::describe`] from a class and its contact sites.
pub fn describe_shape(shape: Shape, contacts: &[ContactSite]) -> String {
    let sites = site_labels(contacts);
    format!(
        "{shape} ({}{})",
        count_sites(contacts.len()),
        if sites.is_empty() {
            String::new()
        } else {
            format!(" at points {}", sites.join(", "))
        }
    )
}

/// Each contact site as `first-second`, e.g. `31-68`.
pub fn site_labels(contacts: &[ContactSite]) -> Vec<String> {
    contacts
        .iter()
        .map(|c| format!("{}-{}", c.first, c.second))
        .collect()
}

/// `1 contact site`, `2 contact sites`.
pub fn count_sites(count: usize) -> String {
    format!("{count} contact site{}", if count == 1 { "" } else { "s" })
}
