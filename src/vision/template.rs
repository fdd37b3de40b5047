//! Identification by the described top as a whole. Each described robot's
//! top is rendered ([`TeamTops::layers`], the drawing the synthetic camera
//! paints) into a template: probe points in the robot frame, each with the
//! colour class that robot shows there, or black. A team-coloured blob is a
//! candidate top; the template is laid over the pixels around it at every
//! heading (turned about the team patch's centre, which the blob's
//! barycentre pins down), each probe reads its pixel's class, and each
//! robot's template is scored against what the probes read:
//!
//! * a probe on a patch scores +1 when the pixel has the patch's class, -1
//!   when it has another patch's class, and -0.5 when it is black (a dim
//!   or blurred pixel, or a patch laid off the top);
//! * a probe in black space scores -1 when the pixel has a patch class
//!   (the thesis's black-space check, pixel by pixel: a stray pixel costs a
//!   little, a patch where the layout has none costs a lot);
//!
//! divided by the number of patch probes. The best robot wins if it scores
//! at least `min_score`, beats every other robot by `id_margin`, and no
//! more than `black_space_share` of its black probes show colour; the
//! reasons for every candidate turned down are kept.
//!
//! Probes stay a little away from every edge of every layout (JPEG and
//! focus blur mix colours there), so each reads the inside of one region.
//! The search is coarse (every 10 degrees, a quarter of the probes), then
//! fine (to half a degree, all probes).

use crate::camera::tops::{Layer, Paint, TeamTops};

/// The probe label of black space.
pub const DARK: u8 = 255;
/// The probe label of "not the team's colour" (the opponents' template,
/// whose identification patches are not matched).
pub const NOT_TEAM: u8 = 254;
/// The probe label of black space too near a patch to judge: colour bleeds
/// out of a patch by a pixel or two (focus blur, JPEG's chroma), so black
/// within twice the clearance of a patch is not read.
pub const NEAR_PATCH: u8 = 253;
/// The probe label of an identification patch of some robot or other:
/// any patch colour but the team's, or a pixel nearest to one of ours.
pub const ANY_PATCH: u8 = 252;
/// The class of a pixel of no colour class (what the lookup table and its
/// nearest identification colour give for black).
const BACKGROUND: u8 = crate::msg::v1::ColourClass::Background as u8;

/// Thresholds of the match, settable in a vision file's `[matching]`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct MatchConfig {
    /// The least score a robot's template must reach (1 is a perfect
    /// match; 0 is as much wrong as right).
    pub min_score: f64,
    /// The evidence the winning robot needs over every other robot: where
    /// their layouts differ, the share of probes that show its layout less
    /// the share that show the other's (from -1 to 1).
    pub id_margin: f64,
    /// The black-space check: whether colour in a layout's black space
    /// counts against it, and turns the match down when its black probes
    /// show a patch class at more than `black_space_share` times as many
    /// probes as its identification patches have.
    pub black_space_check: bool,
    pub black_space_share: f64,
    /// The least score of an opponent's top (its team patch's shape).
    pub opponent_min_score: f64,
    /// After identification, a rigid fit of the identification blobs'
    /// barycentres refines the pose when it fits within this (RMS, mm).
    pub max_error_mm: f64,
}

impl Default for MatchConfig {
    fn default() -> Self {
        MatchConfig { min_score: 0.55, id_margin: 0.3, black_space_check: true, black_space_share: 0.25, opponent_min_score: 0.5, max_error_mm: 1.5 }
    }
}

impl MatchConfig {
    /// Check the thresholds; `file` names the vision file.
    pub fn check(&self) -> Result<(), String> {
        let share = |name: &str, v: f64| if v.is_finite() && (0.0..=1.0).contains(&v) { Ok(()) } else { Err(format!("matching.{name} must be 0 to 1, got {v}")) };
        share("min_score", self.min_score)?;
        share("id_margin", self.id_margin)?;
        share("black_space_share", self.black_space_share)?;
        share("opponent_min_score", self.opponent_min_score)?;
        if !(self.max_error_mm.is_finite() && (0.0..=50.0).contains(&self.max_error_mm)) {
            return Err(format!("matching.max_error_mm must be 0 to 50 mm, got {}", self.max_error_mm));
        }
        Ok(())
    }
}

/// One robot's template: what it shows at every probe.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotTemplate {
    pub id: u32,
    /// Per probe: a class index, [`DARK`] or [`NOT_TEAM`].
    expect: Vec<u8>,
    /// The probes that count, with what they expect: all of them, and
    /// the coarse search's (probe index, expectation), black space left
    /// out when the black-space check is off is decided at match time.
    all: Vec<(u16, u8)>,
    coarse: Vec<(u16, u8)>,
    /// Probes on a patch (the score's denominator).
    painted: f64,
    /// Probes on the identification patches (not the team patch).
    id_painted: f64,
    /// The identification patches as blobs would show them: class, the
    /// barycentre of the patch's visible part in the robot frame, relative
    /// to the team patch's, and its visible area (mm²).
    pub slots: Vec<(u8, (f64, f64), f64)>,
}

impl RobotTemplate {
    fn new(id: u32, expect: Vec<u8>, coarse: &[usize], slots: Vec<(u8, (f64, f64), f64)>, team: u8) -> RobotTemplate {
        let painted = expect.iter().filter(|&&e| e <= ANY_PATCH).count() as f64;
        let id_painted = expect.iter().filter(|&&e| e <= ANY_PATCH && e != team).count() as f64;
        let counts = |i: usize| expect[i] != NEAR_PATCH;
        let all = (0..expect.len()).filter(|&i| counts(i)).map(|i| (i as u16, expect[i])).collect();
        let coarse = coarse.iter().copied().filter(|&i| counts(i)).map(|i| (i as u16, expect[i])).collect();
        RobotTemplate { id, expect, all, coarse, painted, id_painted, slots }
    }
}

/// A team's tops compiled for matching.
#[derive(Clone, Debug, PartialEq)]
pub struct TeamTemplate {
    /// The team patch's class.
    pub team: u8,
    /// The barycentre of the team patch's visible part, robot frame.
    pub team_centre: (f64, f64),
    /// The team patch's visible area, mm².
    pub team_area_mm2: f64,
    pub size_mm: f64,
    /// Probe points in the robot frame relative to the team patch's
    /// barycentre.
    probes: Vec<(f64, f64)>,
    /// The probes of the coarse search.
    coarse: Vec<usize>,
    pub robots: Vec<RobotTemplate>,
    /// The coarse search's probes that some robot counts.
    read_coarse: Vec<(u16, u8)>,
}

/// The region of a top at a point: the index of the topmost layer there.
fn layer_at(layers: &[Layer], x: f64, y: f64) -> Option<usize> {
    layers.iter().rposition(|l| crate::camera::tops::inside(&l.outline, x, y))
}

/// The visible part of a layer: barycentre and area (mm²).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Part {
    centre: (f64, f64),
    area: f64,
}

/// The visible parts of a top's layers: per layer, where it is topmost,
/// sampled every half millimetre.
fn visible_parts(layers: &[Layer], size_mm: f64) -> Vec<Part> {
    let step = 0.5;
    let n = (size_mm / step).ceil() as i32;
    let mut sums = vec![[0.0f64; 3]; layers.len()];
    for i in 0..n {
        for k in 0..n {
            let (x, y) = (-size_mm / 2.0 + (f64::from(i) + 0.5) * step, -size_mm / 2.0 + (f64::from(k) + 0.5) * step);
            if let Some(l) = layer_at(layers, x, y) {
                let m = &mut sums[l];
                m[0] += 1.0;
                m[1] += x;
                m[2] += y;
            }
        }
    }
    sums.into_iter()
        .map(|m| {
            if m[0] == 0.0 {
                return Part::default();
            }
            Part { centre: (m[1] / m[0], m[2] / m[0]), area: m[0] * step * step }
        })
        .collect()
}

impl TeamTemplate {
    /// Compile `tops` for matching: the robots it lists (or, with
    /// `opponent`, one template of the team patch's shape alone), the team
    /// patch in class `team`, every colour looked up by `class` (`None`: a
    /// class with no index). `probe_mm` is the probe spacing and
    /// `clearance_mm` how far every probe stays from an edge: about a pixel
    /// at the field's scale.
    pub fn compile(
        tops: &TeamTops,
        team: u8,
        class: impl Fn(&str) -> Option<u8>,
        opponent: bool,
        probe_mm: f64,
        clearance_mm: f64,
    ) -> Result<TeamTemplate, String> {
        let team_name = "\u{0}team";
        // An opponent's template is its drawing with the default patches,
        // or one per robot it lists, whose patches match any colour.
        let ids: Vec<u32> = if opponent && tops.robots.is_empty() { vec![u32::MAX] } else { tops.robots.iter().map(|r| r.id).collect() };
        let layouts: Vec<Vec<Layer>> = ids.iter().map(|&id| tops.layers(id, team_name)).collect();
        let label = |p: &Paint| -> Result<u8, String> {
            match p {
                Paint::Dark => Ok(DARK),
                Paint::Class(n) if n == team_name => Ok(team),
                Paint::Class(n) => class(n).ok_or_else(|| format!("colour class {n:?} is not calibrated")),
            }
        };
        // The team patch's visible part, the same in every layout.
        let first = layouts.first().ok_or("no robots to match")?;
        let parts = visible_parts(first, tops.size_mm);
        let team_part = parts.get(1).copied().ok_or("no team patch")?;
        let ((tx, ty), team_area) = (team_part.centre, team_part.area);
        if team_area <= 0.0 {
            return Err("the team patch is hidden by the other patches or the border".to_owned());
        }
        // Probes: a grid, each at least `clearance_mm` inside one region
        // of every layout.
        let half = tops.size_mm / 2.0;
        let n = (tops.size_mm / probe_mm).floor() as i32;
        let mut probes = Vec::new();
        let mut coarse = Vec::new();
        let ring: Vec<(f64, f64)> = (0..8).map(|k| f64::from(k) * std::f64::consts::FRAC_PI_4).map(|a| (clearance_mm * a.cos(), clearance_mm * a.sin())).collect();
        for i in 0..=n {
            for k in 0..=n {
                let (x, y) = (-half + (f64::from(i) + 0.5) * tops.size_mm / f64::from(n + 1), -half + (f64::from(k) + 0.5) * tops.size_mm / f64::from(n + 1));
                let clear = layouts.iter().all(|layers| {
                    let here = layer_at(layers, x, y);
                    here.is_some() && ring.iter().all(|(dx, dy)| paint_of(layers, x + dx, y + dy) == paint_of(layers, x, y))
                });
                if clear {
                    if i % 2 == 0 && k % 2 == 0 {
                        coarse.push(probes.len());
                    }
                    probes.push((x, y));
                }
            }
        }
        let wide: Vec<(f64, f64)> = (0..16).map(|k| f64::from(k) * std::f64::consts::PI / 8.0).map(|a| (2.0 * clearance_mm * a.cos(), 2.0 * clearance_mm * a.sin())).collect();
        let mut robots = Vec::new();
        for (id, layers) in ids.iter().zip(&layouts) {
            let mut expect = Vec::with_capacity(probes.len());
            for &(x, y) in &probes {
                let paint = paint_of(layers, x, y).unwrap_or(&Paint::Dark);
                let l = label(paint)?;
                let near_patch = || wide.iter().any(|(dx, dy)| matches!(paint_of(layers, x + dx, y + dy), Some(Paint::Class(_))));
                expect.push(match l {
                    DARK if near_patch() => NEAR_PATCH,
                    DARK if opponent => NOT_TEAM,
                    l if opponent && l != team => ANY_PATCH,
                    l => l,
                });
            }
            let parts = visible_parts(layers, tops.size_mm);
            let mut slots = Vec::new();
            if !opponent {
                for (layer, part) in layers.iter().zip(parts).skip(2) {
                    if let Paint::Class(_) = layer.paint
                        && part.area > 0.0
                    {
                        slots.push((label(&layer.paint)?, (part.centre.0 - tx, part.centre.1 - ty), part.area));
                    }
                }
            }
            robots.push(RobotTemplate::new(*id, expect, &coarse, slots, team));
        }
        let read_coarse = coarse.iter().copied().filter(|&i| robots.iter().any(|r| r.expect[i] != NEAR_PATCH)).map(|i| (i as u16, 0)).collect();
        let probes = probes.into_iter().map(|(x, y)| (x - tx, y - ty)).collect();
        Ok(TeamTemplate { team, team_centre: (tx, ty), team_area_mm2: team_area, size_mm: tops.size_mm, probes, coarse, robots, read_coarse })
    }

    /// The probes the coarse search reads, and all of them.
    pub fn probe_counts(&self) -> (usize, usize) {
        (self.coarse.len(), self.probes.len())
    }

    /// Whether class `c` is one of this team's identification colours.
    pub fn is_id(&self, c: u8) -> bool {
        self.robots.iter().any(|r| r.slots.iter().any(|s| s.0 == c))
    }
}

/// The paint at a point of a layout.
fn paint_of(layers: &[Layer], x: f64, y: f64) -> Option<&Paint> {
    TeamTops::paint_at(layers, x, y)
}

/// Reads pixel classes around one candidate: the affine map from field
/// millimetres near the candidate to pixels, and the classes of a pixel.
pub struct Reader<F: Fn(i32, i32) -> (u8, u8)> {
    /// Pixel position of the team patch's barycentre.
    pub origin_px: (f64, f64),
    /// d(pixel) / d(field mm), as [[du/dx, du/dy], [dv/dx, dv/dy]].
    pub jacobian: [[f64; 2]; 2],
    /// A pixel's class, and the nearest of the identification colours
    /// ([`crate::vision::colour::Lut::with_nearest`]).
    pub class_at: F,
}

impl<F: Fn(i32, i32) -> (u8, u8)> Reader<F> {
    /// The classes at a point `x_mm, y_mm` from the origin.
    fn read(&self, x_mm: f64, y_mm: f64) -> (u8, u8) {
        let j = &self.jacobian;
        let u = self.origin_px.0 + j[0][0] * x_mm + j[0][1] * y_mm;
        let v = self.origin_px.1 + j[1][0] * x_mm + j[1][1] * y_mm;
        // The nearest pixel: a shifted truncation, as `round` is a call
        // into libm on the baseline target (valid from -1024 px on, and
        // the image holds none of that).
        (self.class_at)((u + 1024.5) as i32 - 1024, (v + 1024.5) as i32 - 1024)
    }
}

/// One candidate matched against a team's template: the best robot (its
/// index in the template), the heading, the scores of every robot, and
/// what the black probes saw.
#[derive(Clone, Debug, PartialEq)]
pub struct Matched {
    pub robot: usize,
    pub theta_rad: f64,
    pub score: f64,
    /// Every robot's best score, by template index: over all probes for
    /// the final two, over the coarse search's for the others.
    pub scores: Vec<f64>,
    /// The other robot of the final comparison, at its own best heading,
    /// and its score.
    pub runner_up: Option<(usize, f64)>,
    /// At the winner's pose, the evidence for it over each robot (by
    /// template index): where their layouts differ, the share of probes
    /// that show the winner's layout less the share that show the
    /// other's.
    pub evidence: Vec<f64>,
    /// The best robot's black probes that showed a patch class: how many,
    /// against how many probes its identification patches have, and the
    /// class seen most.
    pub black_broken: (usize, usize, u8),
}

/// What a probe on a patch costs when its pixel is black: less than a
/// wrong colour (a dim or blurred pixel falls out of its class), but not
/// nothing, or a template laid with its patches off the top would cost
/// nothing.
const UNSEEN: f64 = 0.5;

/// Whether what a probe read is what `expect` says it should be.
#[inline]
fn probe_fits(expect: u8, (seen, nearest): (u8, u8), team: u8, blob: impl Fn(u8) -> bool) -> bool {
    match expect {
        DARK => !blob(seen),
        NOT_TEAM => seen != team,
        NEAR_PATCH => true,
        ANY_PATCH => seen != team && (blob(seen) || nearest != BACKGROUND),
        e if e == team => seen == team,
        e => seen != team && nearest == e,
    }
}

/// The per-probe score of an expectation against what was read; `blob`
/// says whether a class forms blobs (is a patch colour at all).
#[inline]
fn probe_score(expect: u8, (seen, nearest): (u8, u8), team: u8, blob: impl Fn(u8) -> bool) -> f64 {
    match expect {
        DARK => -f64::from(u8::from(blob(seen))),
        NOT_TEAM => -f64::from(u8::from(seen == team)),
        NEAR_PATCH => 0.0,
        ANY_PATCH if seen == team => -1.0,
        ANY_PATCH if blob(seen) || nearest != BACKGROUND => 1.0,
        ANY_PATCH => -UNSEEN,
        e if e == team && seen == team => 1.0,
        e if e == team && blob(seen) => -1.0,
        e if e == team => -UNSEEN,
        // An identification patch: which of the identification colours the
        // pixel is nearest to.
        _ if seen == team => -1.0,
        e if nearest == e => 1.0,
        _ if blob(nearest) => -1.0,
        _ => -UNSEEN,
    }
}

/// The score of `r` against what the probes read: the sum of the probe
/// scores of `list` (probe index, expectation) over the probes on a patch.
#[inline]
fn score_list(list: &[(u16, u8)], seen: &[(u8, u8)], team: u8, blob: &[bool; 256], black: bool) -> f64 {
    let is_blob = |c: u8| blob[usize::from(c)];
    let (mut sum, mut painted) = (0.0, 0u32);
    for &(i, e) in list {
        if e == DARK && !black {
            continue;
        }
        sum += probe_score(e, seen[usize::from(i)], team, is_blob);
        painted += u32::from(e <= ANY_PATCH);
    }
    if painted > 0 { sum / f64::from(painted) } else { f64::NEG_INFINITY }
}

/// The middle of the run of best values (one per step) around the first
/// best, as a fractional index, and the best value.
fn plateau(values: &[f64]) -> (f64, f64) {
    let (arg, max) = values.iter().enumerate().fold((0, f64::NEG_INFINITY), |acc, (k, &v)| if v > acc.1 { (k, v) } else { acc });
    let (mut lo, mut hi) = (arg, arg);
    while lo > 0 && values[lo - 1] >= max - 1e-9 {
        lo -= 1;
    }
    while hi + 1 < values.len() && values[hi + 1] >= max - 1e-9 {
        hi += 1;
    }
    ((lo + hi) as f64 / 2.0, max)
}

/// What the winner's black probes saw: how many of them show a colour of a
/// blob, and the class they show most.
fn black_broken(probes: &[(u16, u8)], seen: &[(u8, u8)], blob: &[bool; 256]) -> (usize, u8) {
    let mut by_class = [0usize; 256];
    let mut broken = 0;
    for &(i, e) in probes {
        let c = seen[usize::from(i)].0;
        if e == DARK && blob[usize::from(c)] {
            broken += 1;
            by_class[usize::from(c)] += 1;
        }
    }
    let worst = (0..256).max_by_key(|&c| (by_class[c], std::cmp::Reverse(c))).unwrap_or(0) as u8;
    (broken, worst)
}

/// The headings (in tens of degrees) to search finely from, given each
/// robot's best coarse (score, heading): the best robot's heading, and the
/// headings of robots near as good that lie 15 degrees or more from every
/// start before (a symmetric team patch leaves the heading to the other
/// patches, so robots may differ), three at most.
fn starts_of(best_coarse: &[(f64, usize)]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..best_coarse.len()).collect();
    order.sort_by(|&a, &b| best_coarse[b].0.total_cmp(&best_coarse[a].0).then(a.cmp(&b)));
    let top = best_coarse[order[0]].0;
    let mut starts: Vec<usize> = Vec::new();
    for &i in &order {
        let (s, k) = best_coarse[i];
        let apart = |a: usize| (k as i32 - a as i32).rem_euclid(36).min((a as i32 - k as i32).rem_euclid(36)) >= 2;
        if s >= top - 0.35 && starts.iter().all(|&a| apart(a)) && starts.len() < 3 {
            starts.push(k);
        }
    }
    starts
}

/// Scores at whole degrees from -5 to +5, the range grown by 5 on a side
/// the best reaches, up to 15; with the range's first degree.
fn grown_range(score_at: &mut impl FnMut(i32) -> f64) -> (Vec<f64>, i32) {
    let (mut lo, mut hi) = (-5i32, 5i32);
    let mut values: Vec<f64> = (lo..=hi).map(&mut *score_at).collect();
    loop {
        let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let at_lo = values[0] >= max - 1e-9 && lo > -15;
        let at_hi = values[values.len() - 1] >= max - 1e-9 && hi < 15;
        if !(at_lo || at_hi) {
            break;
        }
        if at_lo {
            let more: Vec<f64> = (lo - 5..lo).map(&mut *score_at).collect();
            values.splice(0..0, more);
            lo -= 5;
        }
        if at_hi {
            values.extend((hi + 1..=hi + 5).map(&mut *score_at));
            hi += 5;
        }
    }
    (values, lo)
}

/// Match a candidate against `t`, the team patch's barycentre where
/// `reader` is centred, searching every heading:
///
/// 1. every 10 degrees, a quarter of the probes, each robot's best
///    heading;
/// 2. around those, every 2 degrees, each robot;
/// 3. for the best robot, and the second where it came near, every
///    degree, all probes (with `fine`: an opponent's heading matters only
///    to where its centre is, and step 2 places that to a millimetre). A
///    probe stays a little away from every edge, so the best score holds
///    over a small range of headings; the heading is the middle of that
///    range.
pub fn match_top<F: Fn(i32, i32) -> (u8, u8)>(t: &TeamTemplate, reader: &Reader<F>, blob: &[bool; 256], fine: bool, cfg: &MatchConfig) -> Option<Matched> {
    if t.robots.is_empty() || t.probes.is_empty() {
        return None;
    }
    let black = cfg.black_space_check;
    let mut seen = vec![(0u8, 0u8); t.probes.len()];
    let read = |theta: f64, list: &[(u16, u8)], seen: &mut [(u8, u8)]| {
        let (s, c) = theta.sin_cos();
        for &(i, _) in list {
            let (x, y) = t.probes[usize::from(i)];
            seen[usize::from(i)] = reader.read(c * x - s * y, s * x + c * y);
        }
    };
    // 1. Every 10 degrees, a quarter of the probes: each robot's best.
    let mut best_coarse = vec![(f64::NEG_INFINITY, 0usize); t.robots.len()];
    for k in 0..36usize {
        read(k as f64 * 10f64.to_radians(), &t.read_coarse, &mut seen);
        for (r, best) in t.robots.iter().zip(best_coarse.iter_mut()) {
            let s = score_list(&r.coarse, &seen, t.team, blob, black);
            if s > best.0 {
                *best = (s, k);
            }
        }
    }
    let starts = starts_of(&best_coarse);
    // 2. Each robot, every 2 degrees around the starts.
    let step2 = 2f64.to_radians();
    let mut scores = vec![f64::NEG_INFINITY; t.robots.len()];
    let mut headings = vec![0.0; t.robots.len()];
    for &k in &starts {
        let start = f64::from(k as u32) * 10f64.to_radians();
        let rows: Vec<Vec<f64>> = (-4..=4)
            .map(|j| {
                read(start + f64::from(j) * step2, &t.read_coarse, &mut seen);
                t.robots.iter().map(|r| score_list(&r.coarse, &seen, t.team, blob, black)).collect()
            })
            .collect();
        for i in 0..t.robots.len() {
            let (middle, max) = plateau(&rows.iter().map(|row| row[i]).collect::<Vec<_>>());
            if max > scores[i] {
                scores[i] = max;
                headings[i] = start + (middle - 4.0) * step2;
            }
        }
    }
    // 3. The best two robots, every degree, all probes.
    let mut order: Vec<usize> = (0..t.robots.len()).collect();
    order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
    // The runner-up only where it came near: a robot far behind after
    // step 2 cannot win step 3.
    let close = order.len() > 1 && scores[order[1]] >= scores[order[0]] - 0.15;
    let finalists = if !fine { &order[..0] } else if close { &order[..2] } else { &order[..1] };
    let step3 = 1f64.to_radians();
    // (robot, score, probes on a patch that show it) of each finalist.
    let mut fine_scores: Vec<(usize, f64, usize)> = Vec::new();
    for &i in finalists {
        let r = &t.robots[i];
        let mut score_at = |j: i32| {
            read(headings[i] + f64::from(j) * step3, &r.all, &mut seen);
            score_list(&r.all, &seen, t.team, blob, black)
        };
        let (values, lo) = grown_range(&mut score_at);
        let (middle, max) = plateau(&values);
        headings[i] += (middle + f64::from(lo)) * step3;
        scores[i] = max;
        read(headings[i], &r.all, &mut seen);
        let shown = r.all.iter().filter(|&&(p, e)| e <= ANY_PATCH && probe_fits(e, seen[usize::from(p)], t.team, |c| blob[usize::from(c)])).count();
        fine_scores.push((i, max, shown));
    }
    // The best score wins; where two finalists score alike (within 0.02),
    // the one whose patches more of the top shows: a robot with a black
    // slot, turned, can fit a team-mate's top as well as its own layout
    // when a neighbour's patch lies where its own would be, but it shows
    // fewer patches.
    let alike = |a: &(usize, f64, usize), b: &(usize, f64, usize)| (a.1 - b.1).abs() <= 0.02;
    let robot = fine_scores
        .iter()
        .max_by(|a, b| if alike(a, b) { a.2.cmp(&b.2) } else { a.1.total_cmp(&b.1) }.then(b.0.cmp(&a.0)))
        .map_or(order[0], |f| f.0);
    let r = &t.robots[robot];
    let theta = crate::geom::wrap_angle(headings[robot]);
    read(theta, &r.all, &mut seen);
    let score = scores[robot];
    let is_blob = |c: u8| blob[usize::from(c)];
    let (broken, worst) = black_broken(&r.all, &seen, blob);
    // The evidence for the winner over each other robot, where they
    // differ: over the probes where the two layouts expect different
    // things, the share that show the winner's less the share that show
    // the other's (1: every such probe shows the winner's layout; -1: the
    // other's). Every probe the winner counts was read at its pose above.
    let evidence: Vec<f64> = t
        .robots
        .iter()
        .map(|o| {
            let (mut sum, mut n) = (0.0, 0.0);
            for (i, (&a, &b)) in r.expect.iter().zip(&o.expect).enumerate() {
                if a != b && a != NEAR_PATCH && b != NEAR_PATCH {
                    let fits = |e: u8| f64::from(u8::from(probe_fits(e, seen[i], t.team, is_blob)));
                    sum += fits(a) - fits(b);
                    n += 1.0;
                }
            }
            if n > 0.0 { sum / n } else { f64::INFINITY }
        })
        .collect();
    let winner = fine_scores.iter().find(|f| f.0 == robot).copied();
    // The runner-up counts against the winner only where it is as good a
    // fit and shows about as many patches.
    let runner_up = fine_scores
        .iter()
        .find(|f| f.0 != robot)
        .filter(|f| winner.is_none_or(|w| (f.2 as f64) * 1.2 >= w.2 as f64))
        .map(|f| (f.0, f.1));
    Some(Matched { robot, theta_rad: theta, score, scores, evidence, runner_up, black_broken: (broken, r.id_painted as usize, worst) })
}

/// Why a match was turned down, if it was: too low a score, too close a
/// second robot, or colour in its black space.
pub fn verdict(t: &TeamTemplate, m: &Matched, cfg: &MatchConfig, opponent: bool, name: &dyn Fn(u8) -> String) -> Result<(), String> {
    let id = t.robots[m.robot].id;
    if opponent {
        let min_score = cfg.opponent_min_score;
        return if m.score < min_score { Err(format!("not an opponent's top: its team patch's shape scores {:.2} of at least {min_score:.2}", m.score)) } else { Ok(()) };
    }
    let min_score = cfg.min_score;
    if m.score < min_score {
        return Err(format!("patches do not match: the best, id {id}, scores {:.2} of at least {min_score:.2}", m.score));
    }
    let (broken, id_probes, class) = m.black_broken;
    if cfg.black_space_check && broken > 0 && broken as f64 > cfg.black_space_share * id_probes.max(1) as f64 {
        return Err(format!(
            "black space broken by a blob of class {} ({broken} black probes show colour, as many as {:.0} % of its patches' {id_probes})",
            name(class),
            100.0 * broken as f64 / id_probes.max(1) as f64
        ));
    }
    let weakest = (0..t.robots.len()).filter(|&i| i != m.robot).min_by(|&a, &b| m.evidence[a].total_cmp(&m.evidence[b]).then(a.cmp(&b)));
    if let Some(other) = weakest
        && m.evidence[other] < cfg.id_margin
    {
        return Err(format!(
            "ambiguous: id {id} or id {}: where their patches differ the pixels favour id {id} by only {:.2} (a margin of {:.2} is needed)",
            t.robots[other].id, m.evidence[other], cfg.id_margin
        ));
    }
    // Another robot, at a heading of its own, as good a fit.
    if let Some((other, s)) = m.runner_up
        && s >= m.score - 0.02
    {
        return Err(format!("ambiguous: id {id} scores {:.2}, id {} {s:.2} at another heading", m.score, t.robots[other].id));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::tops::{Border, Patch, Tops};

    /// Classes by name for the tests: yellow 2, green 4, pink 5.
    fn class(n: &str) -> Option<u8> {
        match n {
            "green" => Some(4),
            "pink" => Some(5),
            "violet" => Some(20),
            "red" => Some(21),
            _ => None,
        }
    }

    /// Every class but 0 forms blobs.
    const BLOB: [bool; 256] = {
        let mut t = [true; 256];
        t[0] = false;
        t
    };

    /// The class image of a template's robot drawn at heading `theta`: a
    /// reader that looks the drawing up.
    fn read_drawn<'a>(tops: &'a TeamTops, id: u32, theta: f64) -> impl Fn(i32, i32) -> (u8, u8) + 'a {
        let layers = tops.layers(id, "yellow");
        move |u: i32, v: i32| {
            // One pixel a millimetre, the top centred on (100, 100), y up.
            let (x, y) = (f64::from(u) - 100.0, 100.0 - f64::from(v));
            let (s, c) = theta.sin_cos();
            let (rx, ry) = (c * x + s * y, -s * x + c * y);
            let c = match TeamTops::paint_at(&layers, rx, ry) {
                Some(Paint::Class(n)) if n == "yellow" => 2,
                Some(Paint::Class(n)) => class(n).unwrap_or(0),
                _ => 0,
            };
            (c, c)
        }
    }

    fn reader_for<F: Fn(i32, i32) -> (u8, u8)>(t: &TeamTemplate, theta: f64, class_at: F) -> Reader<F> {
        let (s, c) = theta.sin_cos();
        let (tx, ty) = t.team_centre;
        let (wx, wy) = (c * tx - s * ty, s * tx + c * ty);
        Reader { origin_px: (100.0 + wx, 100.0 - wy), jacobian: [[1.0, 0.0], [0.0, -1.0]], class_at }
    }

    /// A real hall's top: a black border, the team colour over half the
    /// square, two quarter triangles of id colours.
    fn hall_tops() -> TeamTops {
        let h = 37.5;
        let quarter = |colour: &str, a: [f64; 2], b: [f64; 2]| Patch::polygon(colour, &[a, b, [0.0, 0.0]]);
        let mut t = Tops::default().ours;
        t.team_patch = Patch::polygon("", &[[-h, h], [-h, -h], [h, h]]);
        t.border = Some(Border { width_mm: 5.0, colour: String::new() });
        let colours = [("green", "violet"), ("violet", "green"), ("red", "green"), ("green", "green"), ("red", "violet")];
        for (r, (a, b)) in t.robots.iter_mut().zip(colours) {
            r.patches = vec![quarter(a, [h, h], [h, -h]), quarter(b, [h, -h], [-h, -h])];
        }
        t
    }

    #[test]
    fn every_described_top_is_found_with_its_id_and_heading_at_any_heading() {
        for tops in [Tops::default().ours, hall_tops()] {
            let class_of = |n: &str| class(n);
            let t = TeamTemplate::compile(&tops, 2, class_of, false, 3.0, 2.0).unwrap();
            assert!(t.probe_counts().1 > 100, "{:?}", t.probe_counts());
            for (i, r) in tops.robots.iter().enumerate() {
                for k in 0..7 {
                    let theta = -3.0 + 0.9 * f64::from(k);
                    let drawn = read_drawn(&tops, r.id, theta);
                    let m = match_top(&t, &reader_for(&t, theta, &drawn), &BLOB, true, &MatchConfig::default()).unwrap();
                    assert_eq!(m.robot, i, "id {} at {theta}: {:?}", r.id, m.scores);
                    assert!(crate::geom::wrap_angle(m.theta_rad - theta).abs() < 0.045, "id {} at {theta}: {}", r.id, m.theta_rad);
                    assert!(m.score > 0.9, "{m:?}");
                    assert_eq!(verdict(&t, &m, &MatchConfig::default(), false, &|c| c.to_string()), Ok(()));
                }
            }
        }
    }

    #[test]
    fn colour_in_a_black_slot_is_named() {
        // Robot 4 has one green patch and a black slot; paint the slot pink
        // as if a sticker were there: no robot matches, the reason says so.
        let tops = Tops::default().ours;
        let t = TeamTemplate::compile(&tops, 2, class, false, 3.0, 2.0).unwrap();
        let mut odd = tops.clone();
        odd.robots[4].patches.push(Patch::rect("red", [20.0, -20.5], [26.0, 21.0]));
        let drawn = read_drawn(&odd, 4, 0.4);
        let m = match_top(&t, &reader_for(&t, 0.4, &drawn), &BLOB, true, &MatchConfig::default()).unwrap();
        let why = verdict(&t, &m, &MatchConfig::default(), false, &|c| format!("#{c}")).expect_err(&format!("{m:?} {:?}", t.robots[m.robot].id));
        assert!(why.contains("black space broken by a blob of class #21") || why.contains("do not match"), "{why}: {m:?}");
        // Without the sticker, robot 4 itself.
        let drawn = read_drawn(&tops, 4, 0.4);
        let m = match_top(&t, &reader_for(&t, 0.4, &drawn), &BLOB, true, &MatchConfig::default()).unwrap();
        assert_eq!((t.robots[m.robot].id, verdict(&t, &m, &MatchConfig::default(), false, &|c| format!("#{c}"))), (4, Ok(())));
    }
}
