"""Our own exact checker wrapped as a user function (imports the installed package, as a user could)."""
import numpy as np

from planners.collision import segments_free_arrays


def guarded(p0, p1, box):
    """planners.collision's test (1e-9 m guard): True when the segment touches the box."""
    boundary = np.array([-1e300, -1e300, -1e300, 1e300, 1e300, 1e300])
    return not segments_free_arrays(boundary, np.asarray(box[:6], float)[None], np.asarray(p0)[None],
                                    np.asarray(p1)[None])[0]
