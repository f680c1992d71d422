use geomimic::manifold::{KnownManifold, Points};
use geomimic::stats::{MeanSettings, RiemannianGaussian};
#[test]
fn diag() {
    let text = std::fs::read_to_string("target/select-peer/can.csv").unwrap();
    let mut p = Points::new(3);
    let mut q = Points::new(4);
    for l in text.lines().skip(1) {
        let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        let r = (v[0]*v[0]+v[1]*v[1]+v[2]*v[2]).sqrt();
        p.push(&[v[0]/r, v[1]/r, v[2]/r]).unwrap();
        q.push(&v[3..7]).unwrap();
    }
    let f = RiemannianGaussian::fit(&KnownManifold::sphere(2), &p, None, &MeanSettings::default()).unwrap();
    eprintln!("S2 {:?}", &f.mean.history[..f.mean.history.len().min(12)]);
    let f = RiemannianGaussian::fit(&KnownManifold::quaternion(), &q, None, &MeanSettings::default()).unwrap();
    eprintln!("Q {} {:?}", f.mean.iterations, &f.mean.history[..f.mean.history.len().min(60)]);
}
