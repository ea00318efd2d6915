"""Read an OEM with both public Python readers (`oem` and `ccsds-ndm`)
and print, per reader, the number of states and the first and last
state vectors, for the Rust test to compare with what it wrote."""
import sys

from ccsds_ndm.ndm_io import NdmIo
from oem import OrbitEphemerisMessage

path = sys.argv[1]
m = OrbitEphemerisMessage.open(path)
s = m.states
first, last = s[0], s[-1]
print("oem", len(s), *(repr(float(x)) for x in list(first.position) + list(first.velocity) + list(last.position) + list(last.velocity)))
n = NdmIo().from_path(path)
sv = n.body.segment[0].data.state_vector
vec = lambda v: [v.x.value, v.y.value, v.z.value, v.x_dot.value, v.y_dot.value, v.z_dot.value]
print("ccsds-ndm", len(sv), *(repr(float(x)) for x in vec(sv[0]) + vec(sv[-1])))
