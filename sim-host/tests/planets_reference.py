"""Independent implementation of JPL's "Approximate Positions of the
Planets" (Standish, 1800-2050 table) for the ephemeris test: reads epochs
(s TDB past J2000) from argv, prints per epoch the Earth-Jupiter distance
(km) and Jupiter's heliocentric ecliptic longitude (deg), following the
recipe of the JPL document step by step (Kepler's equation by the
document's own iteration, coordinates in the orbital plane, then the
ecliptic, then the equator)."""
import math
import sys

AU = 149597870.7
ELEMENTS = {
    "emb": ([1.00000261, 0.01671123, -0.00001531, 100.46457166, 102.93768193, 0.0],
            [0.00000562, -0.00004392, -0.01294668, 35999.37244981, 0.32327364, 0.0]),
    "jupiter": ([5.20288700, 0.04838624, 1.30439695, 34.39644051, 14.72847983, 100.47390909],
                [-0.00011607, -0.00013253, -0.00183714, 3034.74612775, 0.21252668, 0.20469106]),
}


def heliocentric_ecliptic(body, t_s):
    T = t_s / 86400.0 / 36525.0
    (a, e, I, L, wbar, node) = [x + r * T for x, r in zip(*ELEMENTS[body])]
    w = wbar - node
    M = (L - wbar + 180.0) % 360.0 - 180.0
    estar = math.degrees(e)
    E = M + estar * math.sin(math.radians(M))
    for _ in range(50):
        dM = M - (E - estar * math.sin(math.radians(E)))
        dE = dM / (1.0 - e * math.cos(math.radians(E)))
        E += dE
        if abs(dE) < 1e-14:
            break
    xp = a * (math.cos(math.radians(E)) - e)
    yp = a * math.sqrt(1.0 - e * e) * math.sin(math.radians(E))
    cw, sw = math.cos(math.radians(w)), math.sin(math.radians(w))
    cO, sO = math.cos(math.radians(node)), math.sin(math.radians(node))
    cI, sI = math.cos(math.radians(I)), math.sin(math.radians(I))
    x = (cw * cO - sw * sO * cI) * xp + (-sw * cO - cw * sO * cI) * yp
    y = (cw * sO + sw * cO * cI) * xp + (-sw * sO + cw * cO * cI) * yp
    z = (sw * sI) * xp + (cw * sI) * yp
    return [AU * x, AU * y, AU * z]


for arg in sys.argv[1:]:
    t = float(arg)
    j = heliocentric_ecliptic("jupiter", t)
    e = heliocentric_ecliptic("emb", t)
    d = math.sqrt(sum((p - q) ** 2 for p, q in zip(e, j)))
    lon = math.degrees(math.atan2(j[1], j[0])) % 360.0
    print(f"{d!r} {lon!r}")
