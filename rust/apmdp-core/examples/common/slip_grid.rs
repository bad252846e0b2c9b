//! The 3-d slip gridworld of `benches/vi.py`, shared by the examples (`#[path]`-included).

use apmdp_core::Mdp;

/// The bench's slip grid as CSR (entries in the bench's order, repeated successors kept).
pub fn slip_grid(nx: usize, ny: usize, nz: usize, slip: f64) -> Mdp {
    let n = nx * ny * nz;
    let id = |x: usize, y: usize, z: usize| (x + nx * (y + ny * z)) as i64;
    let (mut sp, mut rp) = (vec![0i64], vec![0i64]);
    let (mut col, mut prob) = (Vec::with_capacity(18 * n), Vec::with_capacity(18 * n));
    for s in 0..n {
        let (x, y, z) = (s % nx, (s / nx) % ny, s / (nx * ny));
        let mv = |dx: i64, dy: i64, dz: i64| {
            let c = |v: usize, d: i64, m: usize| (v as i64 + d).clamp(0, m as i64 - 1) as usize;
            id(c(x, dx, nx), c(y, dy, ny), c(z, dz, nz))
        };
        let (no, so, we, ea, up, dn) = (
            mv(0, 1, 0),
            mv(0, -1, 0),
            mv(-1, 0, 0),
            mv(1, 0, 0),
            mv(0, 0, 1),
            mv(0, 0, -1),
        );
        let me = s as i64;
        for (a, p1, p2) in [
            (no, we, ea),
            (so, we, ea),
            (we, no, so),
            (ea, no, so),
            (up, me, me),
            (dn, me, me),
        ] {
            col.extend([a, p1, p2]);
            prob.extend([1.0 - slip, slip / 2.0, slip / 2.0]);
            rp.push(col.len() as i64);
        }
        sp.push(rp.len() as i64 - 1);
    }
    Mdp::from_csr(&sp, &rp, &col, &prob, None).unwrap()
}

/// The command line's numbers (grid sides first).
pub fn args() -> Vec<usize> {
    std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("arguments are numbers"))
        .collect()
}
