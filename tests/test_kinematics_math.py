"""kinematics.c's own sin_cos and fmod_two_pi against the C library's sin, cos (and sinl, cosl)
and fmod, their independent references: fmod_two_pi is fmod(x, 2 pi) to the bit; sin_cos is
within 1.5 ulp away from the zeros of sin and cos and 1.2 ulp of 1 (1.2 * 2^-53) absolute
everywhere below its limit (dropping its last Taylor term breaks the latter), and the
library's beyond it, at 0, and for NaN."""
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
    double worst_ulp = 0.0, worst_abs = 0.0;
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
        case 4: x = floor(uniform() * 600000.0) * (M_PI / 2.0) * (1.0 + 1e-15 * uniform()); break;
        default: x = ldexp(uniform() - 0.5, (int)(uniform() * 60.0) - 30); break;
        }
        const double a = fmod_two_pi(x), b = fmod(x, tp);
        if (memcmp(&a, &b, sizeof a) != 0) fmod_bad++;
        if (fabs(x) < 1e6) {
            double s, c;
            sin_cos(x, &s, &c);
            const long double rs = sinl(x), rc = cosl(x);
            const double es = (double)fabsl(s - rs), ec = (double)fabsl(c - rc);
            if (es > worst_abs) worst_abs = es;
            if (ec > worst_abs) worst_abs = ec;
            if (fabsl(rs) > 1e-3 && es / (nextafter(fabs((double)rs), INFINITY) - fabs((double)rs)) > worst_ulp)
                worst_ulp = es / (nextafter(fabs((double)rs), INFINITY) - fabs((double)rs));
            if (fabsl(rc) > 1e-3 && ec / (nextafter(fabs((double)rc), INFINITY) - fabs((double)rc)) > worst_ulp)
                worst_ulp = ec / (nextafter(fabs((double)rc), INFINITY) - fabs((double)rc));
        }
    }
    const double specials[] = {0.0, -0.0, tp, -tp, 3.0 * tp, -3.0 * tp, 1e300, -1e300, INFINITY, -INFINITY, NAN,
                               67108864.0 * tp, nextafter(67108864.0 * tp, 0.0), 2e6, -3e7};
    for (unsigned k = 0; k < sizeof specials / sizeof *specials; k++) {
        const double x = specials[k], a = fmod_two_pi(x), b = fmod(x, tp);
        double s, c;
        sin_cos(x, &s, &c);
        const double ls = sin(x), lc = cos(x);
        if (memcmp(&a, &b, sizeof a) != 0 && !(isnan(a) && isnan(b))) special_bad++;
        if (fabs(x) == 0.0 || !(fabs(x) < 1048576.0))   /* the library's, to the bit */
            if ((memcmp(&s, &ls, sizeof s) != 0 || memcmp(&c, &lc, sizeof c) != 0) && !(isnan(s) && isnan(ls)))
                special_bad++;
    }
    printf("%ld %ld %.17g %.17g\n", fmod_bad, special_bad, worst_ulp, worst_abs);
    return 0;
}
"""


@pytest.mark.skipif(GCC is None, reason="gcc not found")
def test_sin_cos_and_fmod_two_pi_against_the_c_library(tmp_path):
    src = project_root() / "fmu_src"
    (tmp_path / "harness.c").write_text(HARNESS)
    exe = tmp_path / "harness"
    subprocess.run([GCC, "-std=c99", "-O2", "-I", str(src), str(tmp_path / "harness.c"), "-o", str(exe), "-lm"],
                   check=True, capture_output=True)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True, timeout=120).stdout.split()
    fmod_bad, special_bad, worst_ulp, worst_abs = int(out[0]), int(out[1]), float(out[2]), float(out[3])
    assert fmod_bad == 0 and special_bad == 0
    assert worst_ulp < 1.5
    assert worst_abs < 1.2 * 2.0 ** -53
