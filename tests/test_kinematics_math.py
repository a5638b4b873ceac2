"""kinematics.c's fmod_two_pi against the C library's fmod, its independent reference: fmod(x, 2 pi)
to the bit, also next to the multiples of 2 pi (where x / 2 pi rounds across an integer), for
zeros, beyond its own range, infinities and NaN."""
import shutil
import subprocess

import pytest

from pyfmu.paths import project_root

GCC = shutil.which("gcc")

HARNESS = r"""
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "kinematics.c"

static double uniform(void) { return rand() / (double)RAND_MAX; }

int main(void)
{
    const double tp = 6.283185307179586;
    long fmod_bad = 0, special_bad = 0;
    srand(12);
    for (long k = 0; k < 600000; k++) {
        double x;
        switch (k % 6) {
        case 0: x = (uniform() - 0.5) * 4000.0; break;
        case 1: x = (uniform() - 0.5) * 2e8; break;
        case 2: {   /* next to multiples of 2 pi, where x / 2 pi rounds across an integer */
            x = floor((uniform() - 0.5) * 1e6) * tp;
            for (int j = (int)(uniform() * 7.0) - 3; j; j += j > 0 ? -1 : 1) x = nextafter(x, j > 0 ? INFINITY : -INFINITY);
            break;
        }
        case 3: x = (uniform() - 0.5) * 20.0; break;
        case 4: x = -floor(uniform() * 1e7) * tp * (1.0 + 1e-15 * uniform()); break;
        default: x = ldexp(uniform() - 0.5, (int)(uniform() * 60.0) - 30); break;
        }
        const double a = fmod_two_pi(x), b = fmod(x, tp);
        if (memcmp(&a, &b, sizeof a) != 0) fmod_bad++;
    }
    const double specials[] = {0.0, -0.0, tp, -tp, 3.0 * tp, -3.0 * tp, 1e300, -1e300, INFINITY, -INFINITY, NAN,
                               67108864.0 * tp, nextafter(67108864.0 * tp, 0.0), 2e6, -3e7};
    for (unsigned k = 0; k < sizeof specials / sizeof *specials; k++) {
        const double x = specials[k], a = fmod_two_pi(x), b = fmod(x, tp);
        if (memcmp(&a, &b, sizeof a) != 0 && !(isnan(a) && isnan(b))) special_bad++;
    }
    printf("%ld %ld\n", fmod_bad, special_bad);
    return 0;
}
"""


@pytest.mark.skipif(GCC is None, reason="gcc not found")
def test_fmod_two_pi_is_the_c_librarys_fmod_to_the_bit(tmp_path):
    src = project_root() / "fmu_src"
    (tmp_path / "harness.c").write_text(HARNESS)
    exe = tmp_path / "harness"
    subprocess.run([GCC, "-std=c99", "-O2", "-I", str(src), str(tmp_path / "harness.c"), "-o", str(exe), "-lm"],
                   check=True, capture_output=True)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True, timeout=120).stdout.split()
    assert out == ["0", "0"], f"fmod_two_pi differs from fmod: {out[0]} random and {out[1]} special arguments"
