//! The layouts: each draws a room or corridor shape, its walls and its
//! route, then the shared steps add a stair and the obstacles, all clear of
//! the route by construction (see [`super::plan`]).

use super::config::{GeneratorConfig, HEADROOM};
use super::plan::{Kind, Mode, Plan, Rect, Stair, GAP, OVERHEAD};
use crate::person::HEIGHT as PERSON_HEIGHT;
use glam::{Vec2, Vec3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// A uniform draw from an inclusive `[min, max]` (a point range is allowed).
pub fn uniform(rng: &mut ChaCha8Rng, r: [f32; 2]) -> f32 {
    if r[1] > r[0] {
        rng.gen_range(r[0]..=r[1])
    } else {
        r[0]
    }
}

pub fn count(rng: &mut ChaCha8Rng, r: [u32; 2]) -> u32 {
    rng.gen_range(r[0]..=r[1])
}

/// Placement attempts per obstacle before it is skipped.
const TRIES: usize = 40;

/// Draws the layout named `layout` (one of [`super::config::LAYOUTS`]).
pub fn draw(layout: &str, rng: &mut ChaCha8Rng, cfg: &GeneratorConfig, clearance: f32) -> Plan {
    let mut plan = match layout {
        "room" => room(rng, cfg, clearance),
        "office" => office(rng, cfg, clearance),
        "ring" => ring(rng, cfg, clearance),
        corridor => corridor_layout(corridor, rng, cfg, clearance),
    };
    stair(&mut plan, rng, cfg);
    furnish(&mut plan, rng, cfg);
    plan.mirror(rng.gen_bool(0.5), rng.gen_bool(0.5));
    plan
}

fn room_size(rng: &mut ChaCha8Rng, cfg: &GeneratorConfig) -> Vec3 {
    Vec3::new(
        uniform(rng, cfg.room_length),
        uniform(rng, cfg.room_width),
        uniform(rng, cfg.room_height),
    )
}

fn room(rng: &mut ChaCha8Rng, cfg: &GeneratorConfig, c: f32) -> Plan {
    let size = room_size(rng, cfg);
    let mut plan = Plan::new("room", size, c);
    if rng.gen_bool(cfg.loop_probability as f64) {
        // A rectangle inset from the walls, walked either way round, around
        // an island: a middle wall (Simple's shape), or what furnish() puts.
        let max_inset = |side: f32| ((side - 2.0 * c - 0.4) / 2.0).max(c + 0.2);
        let mx = uniform(rng, [c + 0.2, max_inset(size.x).min(c + 2.0)]);
        let my = uniform(rng, [c + 0.2, max_inset(size.y).min(c + 2.0)]);
        let (a, b) = (Vec2::new(mx, my), Vec2::new(size.x - mx, size.y - my));
        let mut pts = vec![a, Vec2::new(b.x, a.y), b, Vec2::new(a.x, b.y)];
        if rng.gen_bool(0.5) {
            pts.reverse();
        }
        plan.route = pts;
        plan.mode = Mode::Loop;
        let island = Rect::new(a, b).grow(-c - 0.05);
        if rng.gen_bool(0.5) && island.size().min_element() > 0.2 {
            let s = island.size();
            let thick = uniform(rng, [0.2, 0.5]).min(s.min_element());
            let mid = island.center();
            let rect = if s.x >= s.y {
                Rect::centered(mid, Vec2::new(s.x, thick))
            } else {
                Rect::centered(mid, Vec2::new(thick, s.y))
            };
            let h = uniform(rng, [1.5, size.z]);
            plan.add(Kind::Partition, rect, h, 0.0);
        }
    } else {
        // A wandering ping-pong route: the person turns back at both ends.
        let m = c + 0.3;
        let area = Rect::new(Vec2::splat(m), size.truncate() - Vec2::splat(m));
        let n = count(rng, cfg.waypoints);
        let mut pts: Vec<Vec2> = Vec::new();
        for _ in 0..n {
            let mut best = None;
            for _ in 0..TRIES {
                let p = Vec2::new(
                    uniform(rng, [area.min.x, area.max.x]),
                    uniform(rng, [area.min.y, area.max.y]),
                );
                let far = pts.last().is_none_or(|q| q.distance(p) >= 3.0);
                best = Some(p);
                if far {
                    break;
                }
            }
            pts.push(best.expect("TRIES > 0"));
        }
        plan.route = pts;
        plan.mode = Mode::PingPong;
    }
    plan
}

/// Staggered partitions across the room, alternately from either side; the
/// route snakes through the gaps and turns back at both ends.
fn office(rng: &mut ChaCha8Rng, cfg: &GeneratorConfig, c: f32) -> Plan {
    let size = room_size(rng, cfg);
    let mut plan = Plan::new("office", size, c);
    let t = uniform(rng, [0.1, 0.25]);
    // Clearance beside a partition's face: the route passes its end this far.
    let e = t / 2.0 + c + 0.05;
    let fit = ((size.x / (2.0 * e + 1.0)).floor() as u32)
        .saturating_sub(1)
        .max(1);
    let k = count(rng, cfg.office_partitions).min(fit);
    let spacing = size.x / (k + 1) as f32;
    let gap_min = 2.0 * c + 0.4;
    let gap = uniform(
        rng,
        [gap_min, (size.y * 0.45).max(gap_min).min(gap_min + 1.5)],
    );
    let full = rng.gen_bool(0.4);
    let height = if full {
        size.z
    } else {
        uniform(rng, [1.6, 2.2f32.min(size.z)])
    };
    let mut from_low = rng.gen_bool(0.5);
    let mut pts = Vec::new();
    for i in 0..k {
        let x = spacing * (i + 1) as f32;
        // Attached at y = 0 (gap at the top) or at y = W (gap at the bottom).
        let (rect, gap_y) = if from_low {
            (
                Rect::new(
                    Vec2::new(x - t / 2.0, 0.0),
                    Vec2::new(x + t / 2.0, size.y - gap),
                ),
                size.y - gap / 2.0,
            )
        } else {
            (
                Rect::new(Vec2::new(x - t / 2.0, gap), Vec2::new(x + t / 2.0, size.y)),
                gap / 2.0,
            )
        };
        plan.add(Kind::Partition, rect, height, 0.0);
        if i == 0 {
            pts.push(Vec2::new((c + 0.3).max(1.2).min(x - e), gap_y));
        }
        pts.push(Vec2::new(x - e, gap_y));
        pts.push(Vec2::new(x + e, gap_y));
        if i == k - 1 {
            pts.push(Vec2::new((size.x - (c + 0.3).max(1.2)).max(x + e), gap_y));
        }
        from_low = !from_low;
    }
    pts.dedup();
    plan.route = pts;
    plan.mode = Mode::PingPong;
    plan
}

/// A corridor around a wall block, walked as a loop.
fn ring(rng: &mut ChaCha8Rng, cfg: &GeneratorConfig, c: f32) -> Plan {
    let w = uniform(rng, cfg.corridor_width);
    let g = uniform(rng, cfg.inner_wall);
    let len = uniform(rng, cfg.corridor_length);
    let size = Vec3::new(len, 2.0 * w + g, uniform(rng, cfg.corridor_height));
    let mut plan = Plan::new("ring", size, c);
    plan.add(
        Kind::Block,
        Rect::new(Vec2::new(w, w), Vec2::new(len - w, w + g)),
        size.z,
        0.0,
    );
    let (a, b) = (
        Vec2::splat(w / 2.0),
        Vec2::new(len - w / 2.0, w + g + w / 2.0),
    );
    let mut pts = vec![a, Vec2::new(b.x, a.y), b, Vec2::new(a.x, b.y)];
    if rng.gen_bool(0.5) {
        pts.reverse();
    }
    plan.route = pts;
    plan.mode = Mode::Loop;
    plan
}

/// Straight, L, U and S corridors of width `w`, walked ping-pong along the
/// centre line: each leg runs along x, wall blocks fill between the legs.
fn corridor_layout(kind: &str, rng: &mut ChaCha8Rng, cfg: &GeneratorConfig, c: f32) -> Plan {
    let w = uniform(rng, cfg.corridor_width);
    let len = uniform(rng, cfg.corridor_length);
    let h = uniform(rng, cfg.corridor_height);
    // The ends of the route stand this far from the end walls.
    let end = (c + 0.4).max(1.5);
    let mid = w / 2.0;
    let (name, width, blocks, pts): (&'static str, f32, Vec<Rect>, Vec<Vec2>) = match kind {
        "l-corridor" => {
            let side = uniform(rng, [(w + 5.0).min(len), len.max(w + 5.0)]);
            (
                "l-corridor",
                side,
                vec![Rect::new(Vec2::new(0.0, w), Vec2::new(len - w, side))],
                vec![
                    Vec2::new(end, mid),
                    Vec2::new(len - mid, mid),
                    Vec2::new(len - mid, side - end),
                ],
            )
        }
        "u-corridor" => {
            let g = uniform(rng, cfg.inner_wall);
            let width = 2.0 * w + g;
            let top = width - mid;
            (
                "u-corridor",
                width,
                vec![Rect::new(Vec2::new(0.0, w), Vec2::new(len - w, w + g))],
                vec![
                    Vec2::new(end, mid),
                    Vec2::new(len - mid, mid),
                    Vec2::new(len - mid, top),
                    Vec2::new(end, top),
                ],
            )
        }
        "s-corridor" => {
            let g = uniform(rng, cfg.inner_wall);
            let width = 3.0 * w + 2.0 * g;
            let (y1, y2) = (w + g + mid, width - mid);
            (
                "s-corridor",
                width,
                vec![
                    Rect::new(Vec2::new(0.0, w), Vec2::new(len - w, w + g)),
                    Rect::new(Vec2::new(w, 2.0 * w + g), Vec2::new(len, 2.0 * w + 2.0 * g)),
                ],
                vec![
                    Vec2::new(end, mid),
                    Vec2::new(len - mid, mid),
                    Vec2::new(len - mid, y1),
                    Vec2::new(mid, y1),
                    Vec2::new(mid, y2),
                    Vec2::new(len - end, y2),
                ],
            )
        }
        _ => {
            // Straight: the person weaves a little between the ends.
            let weave = (mid - c).max(0.0) * 0.5;
            let mut pts = vec![Vec2::new(end, mid)];
            let inner = rng.gen_range(0..=2);
            for i in 0..inner {
                let x = end + (len - 2.0 * end) * (i + 1) as f32 / (inner + 1) as f32;
                pts.push(Vec2::new(x, mid + uniform(rng, [-weave, weave])));
            }
            pts.push(Vec2::new(len - end, mid));
            ("corridor", w, Vec::new(), pts)
        }
    };
    let mut plan = Plan::new(name, Vec3::new(len, width, h), c);
    for b in blocks {
        plan.add(Kind::Block, b, h, 0.0);
    }
    plan.route = pts;
    plan.mode = Mode::PingPong;
    plan
}

/// With `stair_probability`, a stair across an axis-aligned route segment
/// long enough to walk onto it and off it on the floor, below the ceiling.
fn stair(plan: &mut Plan, rng: &mut ChaCha8Rng, cfg: &GeneratorConfig) {
    if !rng.gen_bool(cfg.stair_probability as f64) {
        return;
    }
    let rise = uniform(rng, cfg.stair_rise);
    let run = uniform(rng, cfg.stair_run);
    let platform = uniform(rng, cfg.stair_platform);
    let fit = ((plan.size.z - PERSON_HEIGHT - HEADROOM) / rise)
        .floor()
        .max(0.0) as u32;
    let steps = count(rng, cfg.stair_steps).min(fit);
    if steps == 0 {
        return;
    }
    let width = uniform(rng, [1.0, 2.2]);
    let segs: Vec<(Vec2, Vec2)> = plan
        .segments()
        .into_iter()
        .filter(|(a, b)| {
            let d = *b - *a;
            let len = d.length();
            (d.x.abs() < 1e-4 || d.y.abs() < 1e-4)
                && len >= 2.0 * steps as f32 * run + platform + 3.0
        })
        .collect();
    if segs.is_empty() {
        return;
    }
    let (a, b) = segs[rng.gen_range(0..segs.len())];
    let d = b - a;
    let axis = if d.x.abs() > d.y.abs() { 0 } else { 1 };
    let sign = d[axis].signum();
    let mut st = Stair {
        start: a,
        axis,
        sign,
        width,
        steps,
        rise,
        run,
        platform,
    };
    let room = d.length() - st.length();
    let dir = d / d.length();
    for _ in 0..TRIES {
        st.start = a + dir * uniform(rng, [1.5, room - 1.5]);
        // Narrower until it fits between the walls.
        let mut wid = width;
        while wid >= 0.8 {
            st.width = wid;
            let f = st.footprint();
            let clear = f.within(&plan.room())
                && !plan
                    .solids
                    .iter()
                    .filter(|s| s.elevation < OVERHEAD)
                    .any(|s| s.rect.overlaps(&f));
            if clear {
                plan.stairs.push(st);
                return;
            }
            wid -= 0.2;
        }
    }
}

/// Partitions, pillars, desks, low furniture, wall protrusions and beams,
/// each dropped where it finds no free spot.
fn furnish(plan: &mut Plan, rng: &mut ChaCha8Rng, cfg: &GeneratorConfig) {
    let h = plan.size.z;
    let room_like = matches!(plan.layout, "room" | "office");
    if room_like {
        for _ in 0..count(rng, cfg.partitions) {
            let len = uniform(rng, [1.5, 5.0]);
            let thick = uniform(rng, [0.08, 0.2]);
            let height = if rng.gen_bool(0.3) {
                h
            } else {
                uniform(rng, [1.4, 2.2f32.min(h)])
            };
            place(plan, rng, Kind::Partition, height, |rng, p| {
                let s = if rng.gen_bool(0.5) {
                    Vec2::new(len, thick)
                } else {
                    Vec2::new(thick, len)
                };
                Rect::centered(p, s)
            });
        }
        for _ in 0..count(rng, cfg.desks) {
            let s = Vec2::new(uniform(rng, [1.1, 1.8]), uniform(rng, [0.6, 0.9]));
            let height = uniform(rng, [0.72, 0.78]);
            place(plan, rng, Kind::Desk, height, |rng, p| {
                Rect::centered(
                    p,
                    if rng.gen_bool(0.5) {
                        s
                    } else {
                        Vec2::new(s.y, s.x)
                    },
                )
            });
        }
    }
    for _ in 0..count(rng, cfg.pillars) {
        let side = uniform(rng, [0.3, 0.7]);
        place(plan, rng, Kind::Pillar, h, |_, p| {
            Rect::centered(p, Vec2::splat(side))
        });
    }
    for _ in 0..count(rng, cfg.low_furniture) {
        let s = Vec2::new(uniform(rng, [0.4, 2.0]), uniform(rng, [0.4, 0.8]));
        let height = uniform(rng, [0.4, 1.2]);
        place_against_wall(plan, rng, Kind::Furniture, height, s);
    }
    for _ in 0..count(rng, cfg.protrusions) {
        let s = Vec2::new(uniform(rng, [0.4, 1.2]), uniform(rng, [0.2, 0.6]));
        let height = if rng.gen_bool(0.6) {
            h
        } else {
            uniform(rng, [1.0, 2.0])
        };
        place_against_wall(plan, rng, Kind::Protrusion, height, s);
    }
    // Overhead beams across the room's short side, above the person: they
    // only matter to a drone that climbs.
    let beam_top = h - 0.3;
    if beam_top - 0.2 > 2.1 {
        for _ in 0..count(rng, cfg.beams) {
            let thick = uniform(rng, [0.2, 0.4]);
            let deep = uniform(rng, [0.2, (beam_top - 2.1).min(0.5)]);
            let elevation = uniform(rng, [2.1, beam_top - deep]);
            let along_x = plan.size.x < plan.size.y;
            for _ in 0..TRIES {
                let rect = if along_x {
                    let y = uniform(rng, [thick, plan.size.y - thick]);
                    Rect::new(
                        Vec2::new(0.0, y - thick / 2.0),
                        Vec2::new(plan.size.x, y + thick / 2.0),
                    )
                } else {
                    let x = uniform(rng, [thick, plan.size.x - thick]);
                    Rect::new(
                        Vec2::new(x - thick / 2.0, 0.0),
                        Vec2::new(x + thick / 2.0, plan.size.y),
                    )
                };
                let clear = !plan
                    .stairs
                    .iter()
                    .any(|s| s.footprint().grow(GAP).overlaps(&rect))
                    && !plan
                        .solids
                        .iter()
                        .any(|s| s.kind == Kind::Beam && s.rect.grow(1.0).overlaps(&rect));
                if clear {
                    plan.add(Kind::Beam, rect, deep, elevation);
                    break;
                }
            }
        }
    }
}

/// Drops a box of `kind` whose footprint `shape(rng, point)` makes around a
/// uniform point of the room, at the first try that fits.
fn place(
    plan: &mut Plan,
    rng: &mut ChaCha8Rng,
    kind: Kind,
    height: f32,
    mut shape: impl FnMut(&mut ChaCha8Rng, Vec2) -> Rect,
) {
    for _ in 0..TRIES {
        let p = Vec2::new(
            uniform(rng, [0.0, plan.size.x]),
            uniform(rng, [0.0, plan.size.y]),
        );
        let r = shape(rng, p);
        if plan.fits(&r) {
            plan.add(kind, r, height, 0.0);
            return;
        }
    }
}

/// Drops a box of footprint `size` (length along the wall, depth out of it)
/// against a wall beside the route: from a random route point, sideways to
/// the wall, as deep as the route's clearance allows.
fn place_against_wall(plan: &mut Plan, rng: &mut ChaCha8Rng, kind: Kind, height: f32, size: Vec2) {
    let segs = plan.segments();
    if segs.is_empty() {
        return;
    }
    for _ in 0..TRIES {
        let (a, b) = segs[rng.gen_range(0..segs.len())];
        let p = a.lerp(b, rng.gen_range(0.0f32..1.0));
        let d = (b - a).normalize_or_zero();
        // Sideways along an axis, the one closest to the segment's normal.
        let n = d.perp();
        let side = if n.x.abs() > n.y.abs() {
            Vec2::new(n.x.signum(), 0.0)
        } else {
            Vec2::new(0.0, n.y.signum())
        };
        let side = if rng.gen_bool(0.5) { side } else { -side };
        let wall = plan.wall_distance(p, side);
        let depth = size.y.min(wall - plan.clearance - 0.05);
        if !wall.is_finite() || depth < 0.15 {
            continue;
        }
        let face = p + side * wall;
        let along = side.perp().abs();
        let half = (along * size.x + side.abs() * depth) * 0.5;
        let c = face - side * (depth * 0.5 + 1e-3) + along * rng.gen_range(-0.5f32..0.5) * size.x;
        let r = Rect::new(c - half, c + half);
        if plan.fits(&r) {
            plan.add(kind, r, height, 0.0);
            return;
        }
    }
}
