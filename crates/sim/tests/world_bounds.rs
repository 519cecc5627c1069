//! World files whose sizes the loader once accepted but the program could
//! not afford (issue 18): each is now refused at load, naming the key and
//! the limit. Inputs found by the `world` fuzz target (fuzz/) join them
//! here, fed exactly as found.

use skyfollow_sim::world::BUILTIN;
use skyfollow_sim::World;

fn builtin(name: &str) -> &'static str {
    BUILTIN.iter().find(|(n, _)| *n == name).unwrap().1
}

fn refused(text: &str) -> String {
    World::from_toml(text, "bad.toml").unwrap_err().to_string()
}

#[test]
fn a_4e9_metre_box_is_refused_naming_its_size() {
    // `skyfollow preview` spun for minutes drawing this box on the map.
    let text =
        builtin("hallway").replacen("size = [0.8, 0.4, 3.0]", "size = [4294967296, 0.4, 3.0]", 1);
    let e = refused(&text);
    assert!(
        e.contains("box[0] (`protrusion_1`).size[0]") && e.contains("at most 40.6 m"),
        "{e}"
    );
}

#[test]
fn a_4e9_metre_stair_is_refused_naming_its_width() {
    let text = builtin("simple").replacen("width = 2.2", "width = 4294967296", 1);
    let e = refused(&text);
    assert!(
        e.contains("stair[0]") && e.contains(".width") && e.contains("at most 24.6 m"),
        "{e}"
    );
}

#[test]
fn rooms_boxes_stairs_and_routes_stay_inside_the_limits() {
    let tiny = builtin("tiny");
    let e = refused(&tiny.replace("size = [12.0, 3.0, 3.0]", "size = [12.0, 3000.0, 3.0]"));
    assert!(
        e.contains("room.size[1]") && e.contains("at most 1000 m"),
        "{e}"
    );
    // A box that fits in size but sits outside the room.
    let e = refused(&tiny.replace("center = [7.0, 0.2]", "center = [7.0, -50.0]"));
    assert!(e.contains("center") && e.contains("inside the room"), "{e}");
    // A stair that climbs out through the wall.
    let simple = builtin("simple");
    let e = refused(&simple.replace("start = [8.8, 11.0]", "start = [20.0, 11.0]"));
    assert!(e.contains("stair[0]") && e.contains("start"), "{e}");
    // A waypoint far outside the room (the route check sweeps each segment).
    let e = refused(&tiny.replace("[[2.0, 1.5], [10.5, 1.5]]", "[[2.0, 1.5], [1e30, 1.5]]"));
    assert!(
        e.contains("route.waypoints[1]") && e.contains("inside the room"),
        "{e}"
    );
    // The shipped worlds are inside every limit.
    for (name, text) in BUILTIN {
        World::from_toml(text, name).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}
