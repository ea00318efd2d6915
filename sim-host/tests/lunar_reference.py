"""Independent reader of the same SPK kernel for the Earth-Moon kind's
ephemeris test: jplephem (Brandon Rhodes's reader of JPL's DAF/SPK files)
evaluates the Moon, the Sun and the planets' barycentres relative to the
Earth from DE440's segments (0->3, 3->301, 3->399, 0->10, 0->1 ... 0->8).
argv: the kernel, then epochs in s TDB past J2000; prints per epoch one
line: Moon x y z vx vy vz, Sun x y z vx vy vz, then Mercury, Venus, Mars,
Jupiter, Saturn, Uranus, Neptune likewise (km, km/s, ICRF)."""
import sys

from jplephem.spk import SPK

kernel = SPK.open(sys.argv[1])


def state(centre, target, jd1, jd2):
    p, v = kernel[centre, target].compute_and_differentiate(jd1, jd2)
    return list(p), [c / 86400.0 for c in v]


for arg in sys.argv[2:]:
    t = float(arg)
    jd1, jd2 = 2451545.0, t / 86400.0
    emb_moon, emb_moon_v = state(3, 301, jd1, jd2)
    emb_earth, emb_earth_v = state(3, 399, jd1, jd2)
    ssb_emb, ssb_emb_v = state(0, 3, jd1, jd2)
    moon = [a - b for a, b in zip(emb_moon + emb_moon_v, emb_earth + emb_earth_v)]
    line = moon
    for target in (10, 1, 2, 4, 5, 6, 7, 8):
        ssb_b, ssb_b_v = state(0, target, jd1, jd2)
        line += [s - e - g for s, e, g in zip(ssb_b + ssb_b_v, ssb_emb + ssb_emb_v, emb_earth + emb_earth_v)]
    print(" ".join(repr(float(c)) for c in line))
