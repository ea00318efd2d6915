"""Elevation of the spacecraft from the station, by astropy (IAU 2006/2000A
precession-nutation, Earth rotation angle), for the cases sim-host's
tracking test writes: one line per case, the elevation in degrees.

Usage: python3 tracking_reference.py CASES.json
"""
import json
import sys
import warnings

import astropy.units as u
from astropy.coordinates import AltAz, CartesianRepresentation, EarthLocation, GCRS, SkyCoord
from astropy.time import Time
from astropy.utils import iers

# No network: the bundled tables; beyond them UT1 - UTC = 0 and no new leap
# second, the simulator's own assumptions.
iers.conf.auto_download = False
iers.conf.iers_degraded_accuracy = "ignore"
warnings.simplefilter("ignore")

cases = json.load(open(sys.argv[1]))
st = cases["station"]
loc = EarthLocation.from_geodetic(lon=st["longitude_deg"] * u.deg, lat=st["latitude_deg"] * u.deg, height=st["height_m"] * u.m)
for c in cases["cases"]:
    t = Time(2451545.0, c["tdb_s"] / 86400.0, format="jd", scale="tdb")
    p = c["geocentric_km"]
    sc = SkyCoord(CartesianRepresentation(p[0] * u.km, p[1] * u.km, p[2] * u.km), frame=GCRS(obstime=t))
    aa = sc.transform_to(AltAz(obstime=t, location=loc, pressure=0 * u.hPa))
    print(f"{aa.alt.deg:.9f}")
