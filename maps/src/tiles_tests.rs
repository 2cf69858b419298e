use super::*;

/// A 150 x 70 grid (3 x 2 tiles, the last column and row partial) with a few marked cells.
fn marked() -> Grid {
    let mut g = Grid::new(150, 70, 0.05, [-2.0, -1.0]);
    for (x, y, v) in [
        (0, 0, 5),
        (63, 0, -7),
        (64, 0, 9),
        (149, 69, 100),
        (70, 65, -1),
    ] {
        g.set(x, y, v);
    }
    g
}

/// Every tile `sender` sends, applied to `asm`.
fn pass(
    sender: &mut TileSender,
    grid: &Grid,
    anchor: [f64; 2],
    max_changed: usize,
    refresh: usize,
    asm: &mut TileAssembler,
) -> Vec<[i64; 2]> {
    let mut sent = Vec::new();
    sender
        .send(grid, anchor, max_changed, refresh, |e, t, c| {
            sent.push(t);
            asm.apply(*e, t, c)
        })
        .unwrap();
    sent
}

#[test]
fn a_map_survives_its_tiles_exactly() {
    let g = marked();
    let (mut s, mut a) = (TileSender::new(), TileAssembler::new());
    let sent = pass(&mut s, &g, g.origin_m(), 64, 0, &mut a);
    assert_eq!(sent.len(), 6);
    assert!(a.complete());
    assert_eq!(a.grid(), Some(&g));
    assert!(a.take_changed());
    // Nothing changed, nothing sent.
    assert!(pass(&mut s, &g, g.origin_m(), 64, 0, &mut a).is_empty());
    assert!(!a.take_changed());
}

#[test]
fn only_changed_tiles_go_out_and_a_bound_defers_the_rest() {
    let mut g = marked();
    let (mut s, mut a) = (TileSender::new(), TileAssembler::new());
    // Two tiles a pass: the map takes three passes, and is complete only after the last.
    for expected in [false, false, true] {
        assert_eq!(pass(&mut s, &g, g.origin_m(), 2, 0, &mut a).len(), 2);
        assert_eq!(a.complete(), expected);
    }
    g.set(100, 10, 42);
    assert_eq!(pass(&mut s, &g, g.origin_m(), 2, 0, &mut a), vec![[1, 0]]);
    assert_eq!(a.grid(), Some(&g));
}

#[test]
fn a_late_subscriber_holds_the_whole_map_after_one_round_of_refreshes() {
    let g = marked();
    let (mut s, mut early) = (TileSender::new(), TileAssembler::new());
    pass(&mut s, &g, g.origin_m(), 64, 1, &mut early);
    let mut late = TileAssembler::new();
    for round in 0..6 {
        assert!(!late.complete(), "complete after {round} refreshes");
        assert_eq!(pass(&mut s, &g, g.origin_m(), 64, 1, &mut late).len(), 1);
    }
    assert!(late.complete());
    assert_eq!(late.grid(), Some(&g));
}

#[test]
fn a_grown_map_keeps_its_tile_numbers_and_only_new_tiles_are_sent() {
    let g = marked();
    let anchor = g.origin_m();
    let (mut s, mut a) = (TileSender::new(), TileAssembler::new());
    pass(&mut s, &g, anchor, 64, 0, &mut a);
    // One tile more to the west and south: the old six tiles are unchanged.
    let mut big = g.grown(64, 64, 0, 0);
    big.set(0, 0, 77);
    let sent = pass(&mut s, &big, anchor, 64, 0, &mut a);
    assert_eq!(sent.len(), 6, "{sent:?}");
    assert!(
        sent.iter().all(|t| t[0] == -1 || t[1] == -1),
        "only new tiles: {sent:?}"
    );
    assert_eq!(a.grid(), Some(&big));
    assert!(a.complete());
    let e = Extent::of(&big, anchor);
    assert_eq!(e.min_cell, [-64, -64]);
    assert_eq!(e.tiles(), ([-1, -1], [4, 3]));
    // A subscriber that saw only the old map and one new tile keeps the old tiles.
    let mut partial = TileAssembler::new();
    pass(&mut TileSender::new(), &g, anchor, 64, 0, &mut partial);
    let mut cells = [0i8; TILE_CELLS];
    read_tile(&big, &e, [-1, -1], &mut cells);
    partial.apply(e, [-1, -1], &cells).unwrap();
    assert!(!partial.complete(), "five new tiles never came");
    let got = partial.grid().unwrap();
    assert_eq!((got.width(), got.height()), (214, 134));
    assert_eq!(got.get(0, 0), Some(77));
    assert_eq!(got.get(64 + 149, 64 + 69), Some(100));
}

#[test]
fn bad_geometry_is_refused_before_anything_is_allocated() {
    let mut a = TileAssembler::new();
    let cells = [0i8; TILE_CELLS];
    let good = Extent::of(&marked(), [-2.0, -1.0]);
    let cases = [
        Extent { width: 0, ..good },
        Extent {
            width: 20_000,
            ..good
        },
        Extent {
            resolution_m: f64::NAN,
            ..good
        },
        Extent {
            anchor_m: [f64::INFINITY, 0.0],
            ..good
        },
        Extent {
            min_cell: [3, 0],
            ..good
        },
    ];
    for e in cases {
        assert!(a.apply(e, [0, 0], &cells).is_err(), "{e:?}");
    }
    assert_eq!(a.apply(good, [3, 0], &cells), Err(TileError::Outside(3, 0)));
    assert!(a.grid().is_none());
}

#[test]
fn another_anchor_starts_a_new_map() {
    let g = marked();
    let (mut s, mut a) = (TileSender::new(), TileAssembler::new());
    pass(&mut s, &g, g.origin_m(), 64, 0, &mut a);
    let other = Grid::new(64, 64, 0.05, [10.0, 10.0]);
    let mut s2 = TileSender::new();
    pass(&mut s2, &other, other.origin_m(), 64, 0, &mut a);
    assert_eq!(a.grid(), Some(&other));
    assert!(a.complete());
}
