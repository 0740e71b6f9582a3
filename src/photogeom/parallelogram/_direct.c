/*
 * photogeom.parallelogram._direct - the direct solution of van den Heuvel (1997), compiled, for a
 * batch of problems.
 *
 * For every problem (four photo corners, a principal distance c, the sigma of the image
 * coordinates and optionally the four object points) it runs the stages of
 * photogeom.orient_parallelogram with the general numpy functions of
 * photogeom.parallelogram._step1 and photogeom.parallelogram._step2, and gives the
 * same numbers (tests/parallelogram/test_kernel.py checks them against those functions):
 *
 *   1. the corners are finite and form a convex quadrilateral (quadrilateral_status);
 *   2. the rectangularity test of eq. (20): z = |cos| / (sigma |grad cos|) and its p-value;
 *   3. for a rectangle that passes, the minimum-norm corrections that make the angle at P1
 *      right (impose_rectangle: iterated linearisation, Anderson-accelerated);
 *   4. step 1: the distance ratios of eq. (4), the model of eq. (5) with |X_1| = 1, the
 *      width/height ratio of eq. (17) and the angle of eq. (18);
 *   5. step 2 with four known object points: the linear Cayley solution of eqs. (23)-(26)
 *      with the scale of eq. (22) iterated (Aitken-accelerated), after the pre-rotation by
 *      180 degrees that keeps the Cayley form away from its singularity (cayley_similarity).
 *
 * What follows from these outputs alone is not written: omega, phi, kappa are computed from
 * the rotation when the result's are first read (_result_parts.ExteriorOrientationResult), and
 * the test's acceptance is p >= alpha. The output row is 34 numbers, not 38: a batch of
 * 100,000 touches 3 MB less of fresh memory and skips three arctangents a problem.
 *
 * The problems go through in blocks of L. Each stage is a loop over the L lanes of a block
 * whose body is the formula for one problem, written without branches (a condition is a
 * selection), so that the compiler turns it into vector instructions; the iterations of
 * stages 3 and 5 run in lock step, a lane that has converged keeping its values. The
 * triangle determinants are written out in each stage that needs them: a helper with
 * array arguments keeps gcc from vectorising the loop. Only the object points (when each
 * problem has its own, computed once for a run of rows that repeat the same points) and
 * erfc go one problem at a time; atan2 and asin are written out (arctan2, arcsin below) so
 * that they vectorise too.
 *
 * Nothing here raises for bad geometry: every problem gets a code (CODE_* below) naming the
 * first stage that failed, and the caller hands those problems to the general functions,
 * which give the message. The kernel reads and writes plain float64 buffers, holds no
 * Python object while it loops and releases the GIL.
 *
 * refine() (the last section) is the least-squares refinement of the default call, all
 * four object points known and the focal length given, in blocks of L problems in lock step
 * as solve() (the rare search for a second minimum one problem at a time), from the
 * direct solution in solve()'s output rows (photogeom.parallelogram._kernel_refine;
 * tests/parallelogram/test_refine_kernel.py compares it with the numpy engine).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

/* Problems per block: the lanes of every stage loop. */
#define L 8

/* On x86-64, gcc compiles the block solver twice, for AVX2 and for the baseline, and the
 * loader picks the one the processor runs. No FMA: the roundings are the same either way
 * (tests/parallelogram/test_kernel.py builds the baseline alone with PHOTOGEOM_NO_CLONES
 * and compares). */
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(PHOTOGEOM_NO_CLONES)
#define VECTOR_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define VECTOR_CLONES
#endif

/* The stages of a block: always inlined, so that each clone of solve_block compiles them
 * for its own instruction set. */
#define STAGE static inline __attribute__((always_inline))
/* The per-lane arithmetic the stages call (atan2, asin): always
 * inlined too. As plain `static inline` gcc stopped inlining them into solve_block once the
 * refinement's lanes called them as well, and the direct batch lost its vectorised loops
 * (21 -> 33 ms for 100,000 problems on one core). */
#define LANE_MATH static inline __attribute__((always_inline))

/* the larger of two numbers (fmax is a library call) */
static inline double larger(double a, double b) { return a > b ? a : b; }

/* finite (not NaN, not inf), in a form that vectorises */
static inline int is_finite(double a) { return a - a == 0.0; }

/* atan2 and asin without a library call, as selections (no branches), so that a loop over
 * lanes of them vectorises: Cephes' atan (S. L. Moshier), its range reduction at
 * tan(3 pi / 8) and 0.66 and its rational approximation, relative error below 2e-16; a
 * few units in the last place from libm's. For |y| + |x| <= DBL_MAX (T3P8 |x| and
 * |y| + |x| would overflow beyond; the step-1 angle's arguments are bounded far below by
 * the collinearity test of the corners, core.quadrilateral.COLLINEAR_TOLERANCE, the
 * rotations' by 1); two equal subnormals lose 1e-10. */
LANE_MATH double arctan2(double y, double x) {
    const double T3P8 = 2.41421356237309504880, MOREBITS = 6.123233995736765886130E-17;
    const double PIO2 = 1.57079632679489661923, PIO4 = 0.78539816339744830962;
    const double PI = 3.14159265358979323846;
    double ay = fabs(y), ax = fabs(x);
    /* the range of t = |y / x| found without dividing, and the reduced argument by one
     * division: -1 / t = -|x| / |y|, (t - 1) / (t + 1) = (|y| - |x|) / (|y| + |x|) */
    int big = ay > T3P8 * ax, mid = !big && ay > 0.66 * ax;
    double base = big ? PIO2 : mid ? PIO4 : 0.0;
    double tiny = big ? MOREBITS : mid ? 0.5 * MOREBITS : 0.0;
    double a = (big ? -ax : mid ? ay - ax : ay) / (big ? ay : mid ? ay + ax : ax);
    double z = a * a;
    double p = (((-8.750608600031904122785E-1 * z - 1.615753718733365076637E1) * z -
                 7.500855792314704667340E1) * z - 1.228866684490136173410E2) * z -
               6.485021904942025371773E1;
    double q = ((((z + 2.485846490142306297962E1) * z + 1.650270098316988542046E2) * z +
                 4.328810604912902668951E2) * z + 4.853903996359136964868E2) * z +
               1.945506571482613964425E2;
    double r = base + ((a * (z * p / q) + a) + tiny); /* atan(|y / x|) in [0, pi / 2] */
    r = ay + ax == 0.0 ? 0.0 : r; /* both zero (NaN stays NaN, as in atan2) */
    r = copysign(1.0, x) < 0.0 ? PI - r : r; /* signbit(x), in a form gcc vectorises */
    return copysign(r, y);
}

/* asin(s) for |s| <= 1 as atan2(s, sqrt((1 - s)(1 + s))) */
LANE_MATH double arcsin(double s) { return arctan2(s, sqrt((1.0 - s) * (1.0 + s))); }

/* ---------------------------------------------------------------- the output row */
enum {
    OUT_STATISTIC = 0, /* eq. (20): |z| */
    OUT_P_VALUE = 1,
    OUT_IMPOSED = 2,    /* 1.0 where the right angle was imposed on the corners */
    OUT_DISTANCES = 3,  /* 4 */
    OUT_MODEL = 7,      /* 12: X, Y, Z of P1..P4 */
    OUT_RATIO = 19,
    OUT_ANGLE_DEG = 20,
    OUT_ROTATION = 21,  /* 9, row-major, photo frame to object space */
    OUT_CENTRE = 30,    /* 3 */
    OUT_SCALE = 33,
    N_OUT = 34
};

enum {
    CODE_OK = 0,
    CODE_NOT_FINITE = 1,    /* NaN or inf among the corners */
    CODE_QUADRILATERAL = 2, /* collinear, self-intersecting or not convex */
    CODE_FLAT_ANGLE = 3,    /* the angle at P1 does not depend on the corners */
    CODE_IMPOSE = 4,        /* the adjustment to a right angle did not converge */
    CODE_STEP1 = 5,         /* a distance ratio not positive, or an output not finite */
    CODE_STEP2 = 6          /* collinear points, or the scale iteration did not settle */
};

/* What solve() finds of each problem's own object points (its `known` buffer): the parser
 * of the batch leaves this pass over them to the kernel, which reads them anyway. */
enum {
    OBJECT_PARTLY = 0, /* some coordinates NaN: unknown (the general step 2) */
    OBJECT_KNOWN = 1,  /* all twelve finite */
    OBJECT_INF = 2     /* one is +-inf: refused (the parser's message) */
};


/* ================================================ one problem at a time: the object points */

static void cross3(const double u[3], const double v[3], double w[3]) {
    w[0] = u[1] * v[2] - u[2] * v[1];
    w[1] = u[2] * v[0] - u[0] * v[2];
    w[2] = u[0] * v[1] - u[1] * v[0];
}

static double dot3(const double u[3], const double v[3]) {
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
}

/* parallelogram_orientation._collinear of 4 points P (12): on (or within 1e-10 relative
 * of) one line, or coincident. */
static int collinear(const double *P) {
    double d[3][3], a2 = 0.0, l2 = 0.0;
    for (int i = 0; i < 3; i++)
        for (int k = 0; k < 3; k++) d[i][k] = P[3 * (i + 1) + k] - P[k];
    for (int i = 0; i < 3; i++) {
        double n = dot3(d[i], d[i]);
        if (n > l2) l2 = n;
        for (int j = i + 1; j < 3; j++) {
            double w[3];
            cross3(d[i], d[j], w);
            n = dot3(w, w);
            if (n > a2) a2 = n;
        }
    }
    return (a2 <= 1e-20 * l2 * l2) || (l2 <= 0);
}

/* The columns e1, e2, e3 of parallelogram_orientation._edge_frame: E[j][k] is component k
 * of e_j. */
static void edge_frame(const double *P, double E[3][3]) {
    double e1[3], e2[3], e3[3];
    for (int k = 0; k < 3; k++) {
        e1[k] = P[3 + k] - P[k];
        e2[k] = P[6 + k] - P[k];
    }
    cross3(e1, e2, e3);
    double i1 = 1.0 / sqrt(dot3(e1, e1)), i3 = 1.0 / sqrt(dot3(e3, e3));
    for (int k = 0; k < 3; k++) {
        e1[k] = e1[k] * i1;
        e3[k] = e3[k] * i3;
    }
    cross3(e3, e1, e2);
    memcpy(E[0], e1, sizeof e1);
    memcpy(E[1], e2, sizeof e2);
    memcpy(E[2], e3, sizeof e3);
}

/* What step 2 needs of the four object points; computed once for a whole batch when all
 * problems share them. */
typedef struct {
    int bad;        /* collinear, or no edge frame */
    double mean[3]; /* of the points */
    double b[4][3]; /* the centred points */
    double bb;      /* sum |b|^2 */
    double E[3][3]; /* edge_frame */
} ObjectFrame;

static void object_frame(const double obj[12], ObjectFrame *F) {
    for (int k = 0; k < 3; k++) F->mean[k] = (obj[k] + obj[3 + k] + obj[6 + k] + obj[9 + k]) / 4;
    for (int i = 0; i < 4; i++)
        for (int k = 0; k < 3; k++) F->b[i][k] = obj[3 * i + k] - F->mean[k];
    F->bb = dot3(F->b[0], F->b[0]);
    for (int i = 1; i < 4; i++) F->bb += dot3(F->b[i], F->b[i]);
    edge_frame(obj, F->E);
    F->bad = collinear(obj) || !isfinite(F->E[0][0] + F->E[1][1] + F->E[2][2]);
}

/* ============================================================ a block of L lanes */

/* quadrilateral_status per lane: CODE_NOT_FINITE, CODE_QUADRILATERAL (three corners on or
 * near one line, self-intersecting, not convex) or CODE_OK. The corners are centred and
 * scaled first, as in the general function, so that squares of huge coordinates stay
 * finite. */
STAGE void quadrilateral_codes(const double x[4][L], const double y[4][L], double tolerance,
                               int code[L]) {
    for (int j = 0; j < L; j++) {
        double X0 = x[0][j], X1 = x[1][j], X2 = x[2][j], X3 = x[3][j];
        double Y0 = y[0][j], Y1 = y[1][j], Y2 = y[2][j], Y3 = y[3][j];
        int fin = is_finite(X0) & is_finite(X1) & is_finite(X2) & is_finite(X3) &
                  is_finite(Y0) & is_finite(Y1) & is_finite(Y2) & is_finite(Y3);
        double mx = (X0 + X1 + X2 + X3) / 4.0, my = (Y0 + Y1 + Y2 + Y3) / 4.0;
        X0 -= mx, X1 -= mx, X2 -= mx, X3 -= mx;
        Y0 -= my, Y1 -= my, Y2 -= my, Y3 -= my;
        double scale = larger(larger(larger(fabs(X0), fabs(Y0)), larger(fabs(X1), fabs(Y1))),
                              larger(larger(fabs(X2), fabs(Y2)), larger(fabs(X3), fabs(Y3))));
        double inv = scale > 0 ? 1.0 / scale : 1.0;
        X0 *= inv, X1 *= inv, X2 *= inv, X3 *= inv;
        Y0 *= inv, Y1 *= inv, Y2 *= inv, Y3 *= inv;
        /* twice the signed areas of the triangles (P_{m+1}, P_{m+2}, P_{m+3}) */
        double D0 = (X2 - X1) * (Y3 - Y1) - (X3 - X1) * (Y2 - Y1);
        double D1 = (X3 - X2) * (Y0 - Y2) - (X0 - X2) * (Y3 - Y2);
        double D2 = (X0 - X3) * (Y1 - Y3) - (X1 - X3) * (Y0 - Y3);
        double D3 = (X1 - X0) * (Y2 - Y0) - (X2 - X0) * (Y1 - Y0);
        double l01 = (X0 - X1) * (X0 - X1) + (Y0 - Y1) * (Y0 - Y1);
        double l02 = (X0 - X2) * (X0 - X2) + (Y0 - Y2) * (Y0 - Y2);
        double l03 = (X0 - X3) * (X0 - X3) + (Y0 - Y3) * (Y0 - Y3);
        double l12 = (X1 - X2) * (X1 - X2) + (Y1 - Y2) * (Y1 - Y2);
        double l13 = (X1 - X3) * (X1 - X3) + (Y1 - Y3) * (Y1 - Y3);
        double l23 = (X2 - X3) * (X2 - X3) + (Y2 - Y3) * (Y2 - Y3);
        double longest2 = larger(larger(larger(l01, l02), larger(l03, l12)), larger(l13, l23));
        double near = tolerance * longest2;
        int line = (longest2 == 0) | (fabs(D0) <= near) | (fabs(D1) <= near) |
                   (fabs(D2) <= near) | (fabs(D3) <= near);
        /* two of each sign: self-intersecting; one of one sign: not convex */
        int positive = (D0 > 0) + (D1 > 0) + (D2 > 0) + (D3 > 0);
        int convex = (positive == 0) | (positive == 4);
        code[j] = !fin ? CODE_NOT_FINITE : (line | !convex) ? CODE_QUADRILATERAL : CODE_OK;
    }
}

/* cos of the angle at P1 (eqs. 4, 5, 18) and its gradient with respect to x_i, y_i by
 * reverse-mode differentiation (parallelogram._cos_angle_gradient). */
STAGE void cos_angle_gradient(const double x[4][L], const double y[4][L],
                                      const double c[L], double cosine[L], double gx[4][L],
                                      double gy[4][L]) {
    for (int j = 0; j < L; j++) {
        double X0 = x[0][j], X1 = x[1][j], X2 = x[2][j], X3 = x[3][j];
        double Y0 = y[0][j], Y1 = y[1][j], Y2 = y[2][j], Y3 = y[3][j];
        /* twice the signed areas D_m of the triangles (P_{m+1}, P_{m+2}, P_{m+3}); with the
         * common third component -c the determinants of eq. (4) are -c D_m */
        double D0 = (X2 - X1) * (Y3 - Y1) - (X3 - X1) * (Y2 - Y1);
        double D1 = (X3 - X2) * (Y0 - Y2) - (X0 - X2) * (Y3 - Y2);
        double D3 = (X1 - X0) * (Y2 - Y0) - (X2 - X0) * (Y1 - Y0);
        double C1 = D1 / D0, C3 = D3 / D0, cc = c[j];
        double ux = C1 * X1 - X0, uy = C1 * Y1 - Y0;
        double vx = C3 * X3 - X0, vy = C3 * Y3 - Y0;
        double du = cc * (C1 - 1.0), dv = cc * (C3 - 1.0);
        double uv = ux * vx + uy * vy + du * dv;
        double uu = ux * ux + uy * uy + du * du;
        double vv = vx * vx + vy * vy + dv * dv;
        double s = 1.0 / sqrt(uu * vv);
        double cs = uv * s;
        double g_uu = -cs / (2 * uu), g_vv = -cs / (2 * vv);
        double ubx = s * vx + 2 * g_uu * ux, uby = s * vy + 2 * g_uu * uy;
        double vbx = s * ux + 2 * g_vv * vx, vby = s * uy + 2 * g_vv * vy;
        double dub = s * dv + 2 * g_uu * du;
        double dvb = s * du + 2 * g_vv * dv;
        double GX0 = -(ubx + vbx), GX1 = C1 * ubx, GX2 = 0.0, GX3 = C3 * vbx;
        double GY0 = -(uby + vby), GY1 = C1 * uby, GY2 = 0.0, GY3 = C3 * vby;
        double Cb1 = ubx * X1 + uby * Y1 + cc * dub;
        double Cb3 = vbx * X3 + vby * Y3 + cc * dvb;
        /* the adjoint of D_1 (its corners P3, P4, P1) */
        double d = Cb1 / D0;
        GX2 = GX2 + d * (Y3 - Y0);
        GY2 = GY2 + d * (X0 - X3);
        GX3 = GX3 + d * (Y0 - Y2);
        GY3 = GY3 - d * (X0 - X2);
        GX0 = GX0 - d * (Y3 - Y2);
        GY0 = GY0 + d * (X3 - X2);
        /* of D_3 (P1, P2, P3) */
        d = Cb3 / D0;
        GX0 = GX0 + d * (Y1 - Y2);
        GY0 = GY0 + d * (X2 - X1);
        GX1 = GX1 + d * (Y2 - Y0);
        GY1 = GY1 - d * (X2 - X0);
        GX2 = GX2 - d * (Y1 - Y0);
        GY2 = GY2 + d * (X1 - X0);
        /* of D_0 (P2, P3, P4) */
        d = -(Cb1 * C1 + Cb3 * C3) / D0;
        GX1 = GX1 + d * (Y2 - Y3);
        GY1 = GY1 + d * (X3 - X2);
        GX2 = GX2 + d * (Y3 - Y1);
        GY2 = GY2 - d * (X3 - X1);
        GX3 = GX3 - d * (Y2 - Y1);
        GY3 = GY3 + d * (X2 - X1);
        cosine[j] = cs;
        gx[0][j] = GX0;
        gx[1][j] = GX1;
        gx[2][j] = GX2;
        gx[3][j] = GX3;
        gy[0][j] = GY0;
        gy[1][j] = GY1;
        gy[2][j] = GY2;
        gy[3][j] = GY3;
    }
}

/* Minimum-norm corrections making the angle at P1 right, in the lanes where `todo`: the
 * iterated linearisation of adjustment.adjust_conditions with one condition,
 * v_{k+1} = B_k^T (B_k v_k - g_k) / (B_k B_k^T), with Anderson acceleration of depth 1; a
 * lane is done when the largest change of v falls below 1e-12 of its largest coordinate.
 * Adds the corrections to x, y where done; returns done per lane in `done`. cosine, gx, gy
 * hold the condition and its gradient at the observations and are overwritten. */
STAGE void impose_rectangle(double x[4][L], double y[4][L], const double c[L],
                                    const int todo[L], double cosine[L], double gx[4][L],
                                    double gy[4][L], int done[L]) {
    const int iterations = 12;
    const double tolerance = 1e-12;
    double scale[L], v[8][L], prev_full[8][L], prev_f[8][L];
    int finished[L]; /* done, or nothing to do */
    for (int j = 0; j < L; j++) {
        scale[j] = fabs(x[0][j]);
        for (int i = 0; i < 4; i++)
            scale[j] = larger(scale[j], larger(fabs(x[i][j]), fabs(y[i][j])));
        for (int k = 0; k < 8; k++) v[k][j] = prev_full[k][j] = prev_f[k][j] = 0.0;
        finished[j] = !todo[j];
        done[j] = 0;
    }
    for (int it = 0; it < iterations; it++) {
        int left = 0;
        for (int j = 0; j < L; j++) {
            double n2 = gx[0][j] * gx[0][j] + gy[0][j] * gy[0][j];
            double bv = gx[0][j] * v[0][j] + gy[0][j] * v[4][j];
            for (int i = 1; i < 4; i++) {
                n2 = n2 + gx[i][j] * gx[i][j] + gy[i][j] * gy[i][j];
                bv = bv + gx[i][j] * v[i][j] + gy[i][j] * v[4 + i][j];
            }
            double k = (bv - cosine[j]) / n2;
            double full[8], f[8], change = 0.0;
            for (int i = 0; i < 4; i++) {
                full[i] = gx[i][j] * k;
                full[4 + i] = gy[i][j] * k;
            }
            for (int q = 0; q < 8; q++) {
                f[q] = full[q] - v[q][j];
                change = q ? larger(change, fabs(f[q])) : fabs(f[0]);
            }
            int step_done = change <= tolerance * scale[j];
            double gamma = 0.0;
            if (it) {
                double dd = 0.0, dfd = 0.0;
                for (int q = 0; q < 8; q++) {
                    double df = f[q] - prev_f[q][j];
                    dd = q ? dd + df * df : df * df;
                    dfd = q ? dfd + df * f[q] : df * f[q];
                }
                gamma = dd > 0 ? dfd / dd : 0.0;
            }
            for (int q = 0; q < 8; q++) {
                /* done now: the plain step F(v); going on: the accelerated one */
                double nxt = step_done ? full[q] : full[q] - gamma * (full[q] - prev_full[q][j]);
                v[q][j] = finished[j] ? v[q][j] : nxt;
                prev_full[q][j] = full[q];
                prev_f[q][j] = f[q];
            }
            done[j] = done[j] || (!finished[j] && step_done);
            finished[j] = finished[j] || step_done;
            left += !finished[j];
        }
        if (!left) break;
        double xv[4][L], yv[4][L];
        for (int i = 0; i < 4; i++)
            for (int j = 0; j < L; j++) {
                xv[i][j] = x[i][j] + v[i][j];
                yv[i][j] = y[i][j] + v[4 + i][j];
            }
        cos_angle_gradient(xv, yv, c, cosine, gx, gy);
    }
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < L; j++) {
            x[i][j] = done[j] ? x[i][j] + v[i][j] : x[i][j];
            y[i][j] = done[j] ? y[i][j] + v[4 + i][j] : y[i][j];
        }
}

/* Step 1: distances (eqs. 4, 5), model (eq. 5, |X_1| = 1), ratio (eq. 17); the angle at P1
 * (eq. 18) as the two arguments of its atan2. ok = 0 where a ratio C_i is not positive or
 * not finite. */
STAGE void step1(const double x[4][L], const double y[4][L], const double c[L],
                         double dist[4][L], double model[12][L], double ratio[L],
                         double sin_part[L], double cos_part[L], int ok[L]) {
    for (int j = 0; j < L; j++) {
        double X0 = x[0][j], X1 = x[1][j], X2 = x[2][j], X3 = x[3][j];
        double Y0 = y[0][j], Y1 = y[1][j], Y2 = y[2][j], Y3 = y[3][j], cc = c[j];
        double D0 = (X2 - X1) * (Y3 - Y1) - (X3 - X1) * (Y2 - Y1);
        double D1 = (X3 - X2) * (Y0 - Y2) - (X0 - X2) * (Y3 - Y2);
        double D2 = (X0 - X3) * (Y1 - Y3) - (X1 - X3) * (Y0 - Y3);
        double D3 = (X1 - X0) * (Y2 - Y0) - (X2 - X0) * (Y1 - Y0);
        /* eq. (4); divided (not multiplied by 1 / D0), so that C0 is exactly 1 */
        double C0 = D0 / D0, C1 = D1 / D0, C2 = D2 / D0, C3 = D3 / D0;
        double inv1 = 1.0 / sqrt(X0 * X0 + Y0 * Y0 + cc * cc);
        double d0 = C0 * sqrt(X0 * X0 + Y0 * Y0 + cc * cc);
        double d1 = C1 * sqrt(X1 * X1 + Y1 * Y1 + cc * cc);
        double d2 = C2 * sqrt(X2 * X2 + Y2 * Y2 + cc * cc);
        double d3 = C3 * sqrt(X3 * X3 + Y3 * Y3 + cc * cc);
        dist[0][j] = d0 / d0; /* exactly 1, as the output JSON promises */
        dist[1][j] = d1 / d0;
        dist[2][j] = d2 / d0;
        dist[3][j] = d3 / d0;
        /* eq. (5): X_i = C_i (x_i, y_i, -c) / |(x_1, y_1, -c)| */
        double P0x = C0 * X0 * inv1, P0y = C0 * Y0 * inv1, P0z = -(C0 * cc) * inv1;
        double P1x = C1 * X1 * inv1, P1y = C1 * Y1 * inv1, P1z = -(C1 * cc) * inv1;
        double P2x = C2 * X2 * inv1, P2y = C2 * Y2 * inv1, P2z = -(C2 * cc) * inv1;
        double P3x = C3 * X3 * inv1, P3y = C3 * Y3 * inv1, P3z = -(C3 * cc) * inv1;
        model[0][j] = P0x;
        model[1][j] = P0y;
        model[2][j] = P0z;
        model[3][j] = P1x;
        model[4][j] = P1y;
        model[5][j] = P1z;
        model[6][j] = P2x;
        model[7][j] = P2y;
        model[8][j] = P2z;
        model[9][j] = P3x;
        model[10][j] = P3y;
        model[11][j] = P3z;
        double ux = P1x - P0x, uy = P1y - P0y, uz = P1z - P0z;
        double vx = P3x - P0x, vy = P3y - P0y, vz = P3z - P0z;
        double uu = ux * ux + uy * uy + uz * uz;
        double vv = vx * vx + vy * vy + vz * vz;
        double r = sqrt(uu / vv); /* eq. (17) */
        double w0 = uy * vz - uz * vy, w1 = uz * vx - ux * vz, w2 = ux * vy - uy * vx;
        sin_part[j] = sqrt(w0 * w0 + w1 * w1 + w2 * w2); /* eq. (18) */
        cos_part[j] = ux * vx + uy * vy + uz * vz;
        ratio[j] = r;
        ok[j] = C1 > 0 && C2 > 0 && C3 > 0 && is_finite(C1 + C2 + C3 + r);
    }
}

/* The object points of each lane, as step 2 needs them. */
typedef struct {
    double mean[3][L], b[4][3][L], bb[L], E[3][3][L];
} ObjectLanes;

static void lane_of_frame(const ObjectFrame *f, ObjectLanes *F, int j) {
    for (int k = 0; k < 3; k++) F->mean[k][j] = f->mean[k];
    for (int i = 0; i < 4; i++)
        for (int k = 0; k < 3; k++) F->b[i][k][j] = f->b[i][k];
    F->bb[j] = f->bb;
    for (int i = 0; i < 3; i++)
        for (int k = 0; k < 3; k++) F->E[i][k][j] = f->E[i][k];
}

/* Step 2 in three parts (cayley_similarity): the moment sums, the starting scale of
 * eq. (22) and the pre-rotation; the scale iteration; the rotation and the centre. */
typedef struct {
    double S[23][L]; /* Saa (xx yy zz xy xz yz), Sbb likewise, Sab row-major sum a_i b_j,
                        sum |a|^2 and its inverse, of the centred, pre-rotated model a and
                        the centred object points b */
    double mm[3][L];   /* the mean of the model */
    double sign[3][L]; /* the pre-rotation, a diagonal */
    double lam[L];     /* the scale */
    int ok[L];         /* the model is not collinear and the rough rotation defined */
} Step2Start;

STAGE void step2_start(const double model[restrict 12][L],
                               const ObjectLanes *restrict F, Step2Start *restrict T) {
    for (int j = 0; j < L; j++) {
        double P0x = model[0][j], P0y = model[1][j], P0z = model[2][j];
        double P1x = model[3][j], P1y = model[4][j], P1z = model[5][j];
        double P2x = model[6][j], P2y = model[7][j], P2z = model[8][j];
        double P3x = model[9][j], P3y = model[10][j], P3z = model[11][j];
        /* model points on one line (parallelogram_orientation._collinear) */
        double e1x = P1x - P0x, e1y = P1y - P0y, e1z = P1z - P0z;
        double e2x = P2x - P0x, e2y = P2y - P0y, e2z = P2z - P0z;
        double e3x = P3x - P0x, e3y = P3y - P0y, e3z = P3z - P0z;
        double l2 = larger(larger(e1x * e1x + e1y * e1y + e1z * e1z,
                                  e2x * e2x + e2y * e2y + e2z * e2z),
                           e3x * e3x + e3y * e3y + e3z * e3z);
        double c12x = e1y * e2z - e1z * e2y, c12y = e1z * e2x - e1x * e2z,
               c12z = e1x * e2y - e1y * e2x;
        double c13x = e1y * e3z - e1z * e3y, c13y = e1z * e3x - e1x * e3z,
               c13z = e1x * e3y - e1y * e3x;
        double c23x = e2y * e3z - e2z * e3y, c23y = e2z * e3x - e2x * e3z,
               c23z = e2x * e3y - e2y * e3x;
        double a2 = larger(larger(c12x * c12x + c12y * c12y + c12z * c12z,
                                  c13x * c13x + c13y * c13y + c13z * c13z),
                           c23x * c23x + c23y * c23y + c23z * c23z);
        int line = (a2 <= 1e-20 * l2 * l2) | (l2 <= 0);
        /* centred model a */
        double mx = (P0x + P1x + P2x + P3x) / 4, my = (P0y + P1y + P2y + P3y) / 4,
               mz = (P0z + P1z + P2z + P3z) / 4;
        double a0x = P0x - mx, a0y = P0y - my, a0z = P0z - mz;
        double a1x = P1x - mx, a1y = P1y - my, a1z = P1z - mz;
        double a2x = P2x - mx, a2y = P2y - my, a2z = P2z - mz;
        double a3x = P3x - mx, a3y = P3y - my, a3z = P3z - mz;
        double aa = a0x * a0x + a0y * a0y + a0z * a0z;
        aa += a1x * a1x + a1y * a1y + a1z * a1z;
        aa += a2x * a2x + a2y * a2y + a2z * a2z;
        aa += a3x * a3x + a3y * a3y + a3z * a3z;
        T->lam[j] = sqrt(F->bb[j] / aa); /* eq. (22) */
        /* the pre-rotation from the rough R0 = E_X E_m^T (edge frames e1, e2, e3 of the
         * first three points): only its diagonal is needed */
        double i1 = 1.0 / sqrt(e1x * e1x + e1y * e1y + e1z * e1z);
        double i3 = 1.0 / sqrt(c12x * c12x + c12y * c12y + c12z * c12z);
        double u1x = e1x * i1, u1y = e1y * i1, u1z = e1z * i1;
        double u3x = c12x * i3, u3y = c12y * i3, u3z = c12z * i3;
        double u2x = u3y * u1z - u3z * u1y, u2y = u3z * u1x - u3x * u1z,
               u2z = u3x * u1y - u3y * u1x;
        double rx = F->E[0][0][j] * u1x + F->E[1][0][j] * u2x + F->E[2][0][j] * u3x;
        double ry = F->E[0][1][j] * u1y + F->E[1][1][j] * u2y + F->E[2][1][j] * u3y;
        double rz = F->E[0][2][j] * u1z + F->E[1][2][j] * u2z + F->E[2][2][j] * u3z;
        /* the trace of P R0 for P = I and the three rotations by 180 degrees about x, y, z
         * (diag(1, -1, -1), diag(-1, 1, -1), diag(-1, -1, 1)): the largest wins */
        double best = rx + ry + rz, sx = 1.0, sy = 1.0, sz = 1.0;
        double t = rx - ry - rz;
        int better = t > best;
        best = better ? t : best;
        sx = better ? 1.0 : sx, sy = better ? -1.0 : sy, sz = better ? -1.0 : sz;
        t = -rx + ry - rz;
        better = t > best;
        best = better ? t : best;
        sx = better ? -1.0 : sx, sy = better ? 1.0 : sy, sz = better ? -1.0 : sz;
        t = -rx - ry + rz;
        better = t > best;
        sx = better ? -1.0 : sx, sy = better ? -1.0 : sy, sz = better ? 1.0 : sz;
        T->ok[j] = (!line) & is_finite(rx + ry + rz);
        /* the moment sums of the pre-rotated a and the centred object points b */
        a0x *= sx, a1x *= sx, a2x *= sx, a3x *= sx;
        a0y *= sy, a1y *= sy, a2y *= sy, a3y *= sy;
        a0z *= sz, a1z *= sz, a2z *= sz, a3z *= sz;
        double b0x = F->b[0][0][j], b0y = F->b[0][1][j], b0z = F->b[0][2][j];
        double b1x = F->b[1][0][j], b1y = F->b[1][1][j], b1z = F->b[1][2][j];
        double b2x = F->b[2][0][j], b2y = F->b[2][1][j], b2z = F->b[2][2][j];
        double b3x = F->b[3][0][j], b3y = F->b[3][1][j], b3z = F->b[3][2][j];
        T->S[0][j] = a0x * a0x + a1x * a1x + a2x * a2x + a3x * a3x;
        T->S[1][j] = a0y * a0y + a1y * a1y + a2y * a2y + a3y * a3y;
        T->S[2][j] = a0z * a0z + a1z * a1z + a2z * a2z + a3z * a3z;
        T->S[3][j] = a0x * a0y + a1x * a1y + a2x * a2y + a3x * a3y;
        T->S[4][j] = a0x * a0z + a1x * a1z + a2x * a2z + a3x * a3z;
        T->S[5][j] = a0y * a0z + a1y * a1z + a2y * a2z + a3y * a3z;
        T->S[6][j] = b0x * b0x + b1x * b1x + b2x * b2x + b3x * b3x;
        T->S[7][j] = b0y * b0y + b1y * b1y + b2y * b2y + b3y * b3y;
        T->S[8][j] = b0z * b0z + b1z * b1z + b2z * b2z + b3z * b3z;
        T->S[9][j] = b0x * b0y + b1x * b1y + b2x * b2y + b3x * b3y;
        T->S[10][j] = b0x * b0z + b1x * b1z + b2x * b2z + b3x * b3z;
        T->S[11][j] = b0y * b0z + b1y * b1z + b2y * b2z + b3y * b3z;
        T->S[12][j] = a0x * b0x + a1x * b1x + a2x * b2x + a3x * b3x;
        T->S[13][j] = a0x * b0y + a1x * b1y + a2x * b2y + a3x * b3y;
        T->S[14][j] = a0x * b0z + a1x * b1z + a2x * b2z + a3x * b3z;
        T->S[15][j] = a0y * b0x + a1y * b1x + a2y * b2x + a3y * b3x;
        T->S[16][j] = a0y * b0y + a1y * b1y + a2y * b2y + a3y * b3y;
        T->S[17][j] = a0y * b0z + a1y * b1z + a2y * b2z + a3y * b3z;
        T->S[18][j] = a0z * b0x + a1z * b1x + a2z * b2x + a3z * b3x;
        T->S[19][j] = a0z * b0y + a1z * b1y + a2z * b2y + a3z * b3y;
        T->S[20][j] = a0z * b0z + a1z * b1z + a2z * b2z + a3z * b3z;
        T->S[21][j] = T->S[0][j] + T->S[1][j] + T->S[2][j];
        T->S[22][j] = 1.0 / T->S[21][j];
        T->mm[0][j] = mx;
        T->mm[1][j] = my;
        T->mm[2][j] = mz;
        T->sign[0][j] = sx;
        T->sign[1][j] = sy;
        T->sign[2][j] = sz;
    }
}

/* One linear Cayley solution per lane at the scales lam: with s = b + lam a and
 * d = b - lam a, the least squares of eq. (25) after eliminating w (eq. 26) is
 * (sum |s|^2 I - s s^T) q = 2 lam sum a x b, solved by its adjugate; R by eq. (24); the new
 * scale sum b.(R a) / sum |a|^2. ok = 0 where the normal matrix is singular. */
STAGE void cayley_step(const double S[23][L], const double lam[L], double R[9][L],
                               double next[L], int ok[L]) {
    for (int j = 0; j < L; j++) {
        double axx = S[0][j], ayy = S[1][j], azz = S[2][j], axy = S[3][j], axz = S[4][j],
               ayz = S[5][j];
        double bxx = S[6][j], byy = S[7][j], bzz = S[8][j], bxy = S[9][j], bxz = S[10][j],
               byz = S[11][j];
        double ab0 = S[12][j], ab1 = S[13][j], ab2 = S[14][j], ab3 = S[15][j], ab4 = S[16][j],
               ab5 = S[17][j], ab6 = S[18][j], ab7 = S[19][j], ab8 = S[20][j];
        double aa = S[21][j], inv_aa = S[22][j], l = lam[j], l2 = l * l;
        double tr = (bxx + byy + bzz) + 2 * l * (ab0 + ab4 + ab8) + l2 * aa;
        double mxx = tr - (bxx + 2 * l * ab0 + l2 * axx);
        double myy = tr - (byy + 2 * l * ab4 + l2 * ayy);
        double mzz = tr - (bzz + 2 * l * ab8 + l2 * azz);
        double mxy = -(bxy + l * (ab1 + ab3) + l2 * axy);
        double mxz = -(bxz + l * (ab2 + ab6) + l2 * axz);
        double myz = -(byz + l * (ab5 + ab7) + l2 * ayz);
        double rx = 2 * l * (ab5 - ab7);
        double ry = 2 * l * (ab6 - ab2);
        double rz = 2 * l * (ab1 - ab3);
        double c00 = myy * mzz - myz * myz;
        double c01 = mxz * myz - mxy * mzz;
        double c02 = mxy * myz - mxz * myy;
        double c11 = mxx * mzz - mxz * mxz;
        double c12 = mxy * mxz - mxx * myz;
        double c22 = mxx * myy - mxy * mxy;
        double det = mxx * c00 + mxy * c01 + mxz * c02;
        int regular = fabs(det) > 1e-30 * tr * tr * tr;
        double inv = 1.0 / (regular ? det : 1.0);
        double qx = (c00 * rx + c01 * ry + c02 * rz) * inv;
        double qy = (c01 * rx + c11 * ry + c12 * rz) * inv;
        double qz = (c02 * rx + c12 * ry + c22 * rz) * inv;
        /* eq. (24): R = I + 2 (S + S^2) / (1 + q.q), S = skew(q) */
        double f = 2.0 / (1.0 + (qx * qx + qy * qy + qz * qz));
        double xx = qx * qx, yy = qy * qy, zz = qz * qz;
        double xy = qx * qy, xz = qx * qz, yz = qy * qz;
        double r0 = 1.0 - f * (yy + zz), r1 = f * (xy - qz), r2 = f * (xz + qy);
        double r3 = f * (xy + qz), r4 = 1.0 - f * (xx + zz), r5 = f * (yz - qx);
        double r6 = f * (xz - qy), r7 = f * (yz + qx), r8 = 1.0 - f * (xx + yy);
        double tb = r0 * ab0 + r1 * ab3 + r2 * ab6 + r3 * ab1 + r4 * ab4 + r5 * ab7 + r6 * ab2 +
                    r7 * ab5 + r8 * ab8;
        R[0][j] = r0;
        R[1][j] = r1;
        R[2][j] = r2;
        R[3][j] = r3;
        R[4][j] = r4;
        R[5][j] = r5;
        R[6][j] = r6;
        R[7][j] = r7;
        R[8][j] = r8;
        next[j] = tb * inv_aa;
        ok[j] = regular;
    }
}

/* The scale iteration of cayley_similarity in the lanes where `todo`, in lock step:
 * repeated Cayley solutions with Aitken's delta-squared extrapolation where three scales
 * converge monotonically, until the scale moves by less than 1e-13 (at most 30 steps).
 * Writes the last solution Rc, the scale it used, the final scale and settled per lane. */
STAGE void scale_iteration(const Step2Start *T, const int todo[L], double Rc[9][L],
                                   double used[L], double lam[L], int good[L]) {
    const int max_iterations = 30;
    double before[L], next[L], R[9][L];
    int settled[L], ok[L], regular[L];
    for (int j = 0; j < L; j++) {
        lam[j] = used[j] = T->lam[j];
        before[j] = NAN;
        settled[j] = !todo[j];
        ok[j] = 0;
    }
    for (int it = 0; it < max_iterations; it++) {
        cayley_step(T->S, lam, R, next, regular);
        int moving = 0;
        for (int j = 0; j < L; j++) {
            double old = lam[j], d1 = next[j] - old, d0 = old - before[j];
            /* the ratio d1 / d0 of the last two steps in (0, 0.95), without dividing */
            int jump = ((d1 > 0 && d0 > 0) || (d1 < 0 && d0 < 0)) && fabs(d1) < 0.95 * fabs(d0);
            double extra = next[j] - d1 * d1 / (jump ? d1 - d0 : 1.0);
            jump = jump && is_finite(extra) && extra > 0;
            double nxt = jump ? extra : next[j];
            int keep = settled[j];
            for (int k = 0; k < 9; k++) Rc[k][j] = keep ? Rc[k][j] : R[k][j];
            ok[j] = keep ? ok[j] : regular[j];
            used[j] = keep ? used[j] : old;
            lam[j] = keep ? old : nxt;
            before[j] = keep ? before[j] : (jump ? NAN : old);
            settled[j] = keep || !(fabs(nxt - old) > 1e-13 * fabs(nxt));
            moving += !settled[j];
        }
        if (!moving) break;
    }
    for (int j = 0; j < L; j++) good[j] = todo[j] && ok[j] && settled[j];
}

typedef struct {
    const double *xy, *c, *sigma, *obj;
    Py_ssize_t obj_stride; /* 0: one set of object points for all problems; 12: one each */
    int validate_only, test, impose, has_obj;
    double alpha, collinear_tolerance;
    double *out;
    signed char *codes; /* CODE_* per problem */
    double *adjusted;   /* NULL, or the corners used by step 1 (n, 8) */
    signed char *known; /* NULL, or an OBJECT_* per problem (per-problem points only) */
    ObjectFrame shared;       /* of obj, when obj_stride is 0 */
    int shared_known;         /* ... and all its points are known */
    ObjectLanes shared_lanes; /* ... in every lane */
    ObjectFrame filler;       /* a rectangle, for the lanes without step 2 */
    int stream;               /* a large table: its rows by streaming stores */
} Batch;

/* Rows of results copied to their place in a large output table by streaming stores where
 * the processor has them (SSE2): the table is written once and read later, so its lines
 * need not be read into the cache first (7 % of the time of a batch of 100,000). A small
 * table (fewer than STREAM_ROWS rows, the one-problem call) is read back at once and is
 * copied plainly. stream_done() orders the stores before the caller reads the table. */
#define STREAM_ROWS 4096
#if defined(__SSE2__)
#include <emmintrin.h>
static inline void stream_rows(const double *src, double *dst, Py_ssize_t count) {
    Py_ssize_t k = 0;
    if (((uintptr_t)dst & 15) != 0) { /* float64 buffers are 8-byte aligned at least */
        dst[0] = src[0];
        k = 1;
    }
    for (; k + 1 < count; k += 2) _mm_stream_pd(dst + k, _mm_loadu_pd(src + k));
    for (; k < count; k++) dst[k] = src[k];
}
static inline void stream_done(void) { _mm_sfence(); }
/* lane j of the lane-major rows src[count][L] to dst[0..count) by streaming stores */
static inline void stream_lane(const double *src, int j, double *dst, Py_ssize_t count) {
    Py_ssize_t k = 0;
    if (((uintptr_t)dst & 15) != 0) {
        dst[0] = src[j];
        k = 1;
    }
    for (; k + 1 < count; k += 2)
        _mm_stream_pd(dst + k, _mm_set_pd(src[(k + 1) * L + j], src[k * L + j]));
    for (; k < count; k++) dst[k] = src[k * L + j];
}
#else
static inline void stream_lane(const double *src, int j, double *dst, Py_ssize_t count) {
    for (Py_ssize_t k = 0; k < count; k++) dst[k] = src[k * L + j];
}
static inline void stream_rows(const double *src, double *dst, Py_ssize_t count) {
    memcpy(dst, src, (size_t)count * sizeof(double));
}
static inline void stream_done(void) {}
#endif

/* The object frame of the last per-problem object points met (a batch often repeats the
 * same points row after row): object_frame is a function of the twelve numbers alone, so a
 * row with bit-identical points reuses it and gets the same result. A whole block of such
 * rows takes the frame already spread over the lanes (lanes) instead of copying it into
 * each lane (8 % of a batch of 100,000 with the same points in every row). One per thread;
 * its key is always finite (a frame is made for known points only). */
typedef struct {
    double key[12];
    ObjectFrame frame;
    int valid;
    ObjectLanes lanes; /* the frame in every lane, made when a block first needs it */
    int lanes_valid;
} FrameCache;

static const ObjectFrame *cached_frame(const double *obj, FrameCache *cache) {
    if (!cache->valid || memcmp(cache->key, obj, sizeof cache->key) != 0) {
        memcpy(cache->key, obj, sizeof cache->key);
        object_frame(obj, &cache->frame);
        cache->valid = 1;
        cache->lanes_valid = 0;
    }
    return &cache->frame;
}

/* A problem that every stage accepts, for the lanes past the end of the batch and those
 * refused early, so that no lane computes with NaN or inf. */
static const double FILLER_X[4] = {-1.0, 1.0, 1.0, -1.0}, FILLER_Y[4] = {-1.0, -1.0, 1.0, 1.0};

/* OBJECT_INF or OBJECT_PARTLY of twelve object coordinates not all finite */
static int unknown_state(const double *obj) {
    for (int k = 0; k < 12; k++)
        if (isinf(obj[k])) return OBJECT_INF;
    return OBJECT_PARTLY;
}

/* OBJECT_KNOWN, OBJECT_INF or OBJECT_PARTLY of twelve object coordinates */
static int object_state(const double *obj) {
    int finite = 1;
    for (int k = 0; k < 12; k++) finite &= is_finite(obj[k]);
    return finite ? OBJECT_KNOWN : unknown_state(obj);
}

/* Problems first..first+m-1 (m <= L). */
VECTOR_CLONES
static void solve_block(const Batch *B, FrameCache *cache, Py_ssize_t first, int m) {
    double x[4][L], y[4][L], c[L], sigma[L];
    int code[L], live[L]; /* live: the stages so far accepted the lane */
    /* 1. finite corners, a convex quadrilateral */
    for (int j = 0; j < L; j++) {
        const double *p = j < m ? B->xy + 8 * (first + j) : NULL;
        for (int k = 0; k < 4; k++) {
            x[k][j] = p ? p[2 * k] : FILLER_X[k];
            y[k][j] = p ? p[2 * k + 1] : FILLER_Y[k];
        }
        c[j] = p ? B->c[first + j] : 1.0;
        sigma[j] = p ? B->sigma[first + j] : 1.0;
    }
    quadrilateral_codes(x, y, B->collinear_tolerance, code);
    for (int j = 0; j < L; j++) {
        /* a refused problem computes on as the filler, so that no lane meets NaN or inf */
        int good = code[j] == CODE_OK;
        for (int k = 0; k < 4; k++) {
            x[k][j] = good ? x[k][j] : FILLER_X[k];
            y[k][j] = good ? y[k][j] : FILLER_Y[k];
        }
        c[j] = good ? c[j] : 1.0;
        sigma[j] = good ? sigma[j] : 1.0;
        live[j] = good && !B->validate_only && j < m;
    }
    if (B->validate_only) {
        if (B->known)
            for (int j = 0; j < m; j++)
                B->known[first + j] = (signed char)object_state(B->obj + 12 * (first + j));
        for (int j = 0; j < m; j++) {
            double *o = B->out + (first + j) * N_OUT;
            for (int k = 0; k < N_OUT; k++) o[k] = NAN;
            o[OUT_IMPOSED] = 0.0;
            if (B->adjusted)
                for (int k = 0; k < 8; k++) B->adjusted[8 * (first + j) + k] = NAN;
            B->codes[first + j] = (signed char)code[j];
        }
        return;
    }
    /* 2. the test of eq. (20); 3. the right angle imposed where it passes */
    double z[L], p[L], cosine[L], gx[4][L], gy[4][L];
    int tested[L], accepted[L], imposed[L];
    for (int j = 0; j < L; j++) tested[j] = accepted[j] = imposed[j] = 0;
    if (B->test) {
        cos_angle_gradient(x, y, c, cosine, gx, gy);
        for (int j = 0; j < L; j++) {
            double g2 = gx[0][j] * gx[0][j] + gy[0][j] * gy[0][j];
            for (int i = 1; i < 4; i++) g2 = g2 + gx[i][j] * gx[i][j] + gy[i][j] * gy[i][j];
            double sig_w = sigma[j] * sqrt(g2);
            int flat = !(sig_w > 0);
            z[j] = fabs(cosine[j]) / (flat ? 1.0 : sig_w);
            code[j] = live[j] && flat ? CODE_FLAT_ANGLE : code[j];
            live[j] = live[j] && !flat;
            tested[j] = live[j];
        }
        for (int j = 0; j < L; j++) {
            p[j] = erfc(z[j] / sqrt(2.0));
            accepted[j] = tested[j] && p[j] >= B->alpha;
        }
        if (B->impose) {
            int done[L], any = 0;
            for (int j = 0; j < L; j++) any |= accepted[j];
            if (any) {
                impose_rectangle(x, y, c, accepted, cosine, gx, gy, done);
                for (int j = 0; j < L; j++) {
                    imposed[j] = accepted[j] && done[j];
                    code[j] = accepted[j] && !done[j] ? CODE_IMPOSE : code[j];
                    live[j] = live[j] && (!accepted[j] || done[j]);
                }
            }
        }
    }
    double rows[L][N_OUT]; /* the block's output rows, streamed out at the end */
    /* 4. step 1 */
    double dist[4][L], model[12][L], ratio[L], sin_part[L], cos_part[L], angle[L];
    int fine1[L], stepped1[L], reached1[L];
    for (int j = 0; j < L; j++) reached1[j] = live[j];
    step1(x, y, c, dist, model, ratio, sin_part, cos_part, fine1);
    for (int j = 0; j < L; j++) {
        angle[j] = arctan2(sin_part[j], cos_part[j]) * (180.0 / M_PI);
        /* outputs that overflowed (coordinates near the float limits) are the general
         * functions' too, so that every row the kernel finishes has finite outputs */
        double sum = ratio[j] + angle[j];
#pragma GCC unroll 4
        for (int k = 0; k < 4; k++) sum += dist[k][j];
#pragma GCC unroll 12
        for (int k = 0; k < 12; k++) sum += model[k][j];
        fine1[j] = fine1[j] && is_finite(sum);
        stepped1[j] = live[j] && fine1[j];
        code[j] = live[j] && !fine1[j] ? CODE_STEP1 : code[j];
    }
    /* 5. step 2 where all four object points are known */
    int todo2[L], good2[L];
    double Rc[9][L], used[L], lam[L];
    int any2 = 0;
    for (int j = 0; j < L; j++) todo2[j] = good2[j] = 0;
    if (B->has_obj) {
        ObjectLanes own;
        const ObjectLanes *F = &B->shared_lanes;
        /* a whole block whose rows repeat the cached points and passed step 1: its lanes */
        int cached = B->obj_stride && m == L && cache->valid && !cache->frame.bad;
        for (int j = 0; cached && j < L; j++)
            cached = stepped1[j] &&
                     memcmp(cache->key, B->obj + 12 * (first + j), sizeof cache->key) == 0;
        if (cached) {
            if (!cache->lanes_valid) {
                for (int j = 0; j < L; j++) lane_of_frame(&cache->frame, &cache->lanes, j);
                cache->lanes_valid = 1;
            }
            F = &cache->lanes;
            for (int j = 0; j < L; j++) todo2[j] = 1;
            any2 = 1;
            if (B->known) /* the cached points are known (a frame is made for those only) */
                for (int j = 0; j < L; j++) B->known[first + j] = OBJECT_KNOWN;
        }
        for (int j = 0; !cached && j < L; j++) {
            const ObjectFrame *frame = &B->filler; /* for the lanes without step 2 */
            int known = B->shared_known;
            if (B->obj_stride) {
                /* the lanes past the end of the batch (j >= m) read no points */
                const double *obj = B->obj + 12 * (first + (j < m ? j : 0));
                /* every coordinate finite, without a branch per coordinate */
                int finite = 1;
#pragma GCC unroll 12
                for (int k = 0; k < 12; k++) finite &= is_finite(obj[k]);
                if (B->known && j < m)
                    B->known[first + j] = (signed char)(finite ? OBJECT_KNOWN : unknown_state(obj));
                known = stepped1[j] && finite;
                if (known) frame = cached_frame(obj, cache);
            } else {
                frame = &B->shared;
            }
            /* partly known points: the general step 2 */
            todo2[j] = stepped1[j] && known;
            if (todo2[j] && frame->bad) {
                code[j] = CODE_STEP2;
                todo2[j] = 0;
            }
            if (B->obj_stride) {
                F = &own;
                lane_of_frame(todo2[j] ? frame : &B->filler, &own, j);
            }
            any2 |= todo2[j];
        }
        if (any2) {
            Step2Start T;
            step2_start(model, F, &T);
            for (int j = 0; j < L; j++) {
                code[j] = todo2[j] && !T.ok[j] ? CODE_STEP2 : code[j];
                todo2[j] = todo2[j] && T.ok[j];
            }
            scale_iteration(&T, todo2, Rc, used, lam, good2);
            double X0[3][L];
            for (int j = 0; j < L; j++) {
                code[j] = todo2[j] && !good2[j] ? CODE_STEP2 : code[j];
                /* R = Rc P (P the pre-rotation); X0 = mean X - lam R mean Xm (eq. 26 with w
                 * eliminated) */
                for (int k = 0; k < 9; k++) Rc[k][j] = Rc[k][j] * T.sign[k % 3][j];
                for (int k = 0; k < 3; k++)
                    X0[k][j] = F->mean[k][j] - used[j] * (Rc[3 * k][j] * T.mm[0][j] +
                                                         Rc[3 * k + 1][j] * T.mm[1][j] +
                                                         Rc[3 * k + 2][j] * T.mm[2][j]);
            }
            for (int j = 0; j < m; j++) {
                if (!good2[j]) continue;
                double *o = rows[j];
                for (int k = 0; k < 9; k++) o[OUT_ROTATION + k] = Rc[k][j];
                for (int k = 0; k < 3; k++) o[OUT_CENTRE + k] = X0[k][j];
                o[OUT_SCALE] = lam[j];
            }
        }
    }
    /* the outputs of the stages each problem passed; NaN for the others */
    for (int j = 0; j < m; j++) {
        double *o = rows[j];
        o[OUT_STATISTIC] = tested[j] ? z[j] : NAN;
        o[OUT_P_VALUE] = tested[j] ? p[j] : NAN;
        o[OUT_IMPOSED] = imposed[j];
        for (int k = 0; k < 4; k++) o[OUT_DISTANCES + k] = stepped1[j] ? dist[k][j] : NAN;
        for (int k = 0; k < 12; k++) o[OUT_MODEL + k] = stepped1[j] ? model[k][j] : NAN;
        o[OUT_RATIO] = stepped1[j] ? ratio[j] : NAN;
        o[OUT_ANGLE_DEG] = stepped1[j] ? angle[j] : NAN;
        if (!good2[j])
            for (int k = OUT_ROTATION; k < N_OUT; k++) o[k] = NAN;
        if (B->adjusted) {
            double *a = B->adjusted + 8 * (first + j);
            for (int k = 0; k < 4; k++) {
                a[2 * k] = reached1[j] ? x[k][j] : NAN;
                a[2 * k + 1] = reached1[j] ? y[k][j] : NAN;
            }
        }
        B->codes[first + j] = (signed char)code[j];
    }
    if (B->stream)
        stream_rows(&rows[0][0], B->out + first * N_OUT, (Py_ssize_t)m * N_OUT);
    else
        memcpy(B->out + first * N_OUT, rows, (size_t)m * sizeof rows[0]);
}

/* ============================================================== the refinement */
/*
 * photogeom.parallelogram._refinement (refine_parallelogram) for the problems whose four
 * object points are all known and whose focal length is given, the default call of
 * orient_parallelogram: a resection with the rotation (an increment d, R <- R exp([d]x)) and
 * the projection centre as the 6 unknowns, the 8 photo coordinates as observations. With all
 * twelve object coordinates known the shape conditions (eqs. 17, 20) are data, not
 * constraints: their slot of the bordered matrix has a unit diagonal and no coupling, so the
 * step is that of the 6 x 6 normal equations alone. Every formula follows the numpy engine
 * (_refinement_engine.py: jacobian, equilibration, solve_group, _inverse_at,
 * output_covariances, flip_state), in the same order of operations (but the lanes' step,
 * which factors N as L D L^T without the equilibration: lanes_gauss_newton), so that the two
 * agree to rounding (tests/parallelogram/test_refine_kernel.py); a problem this code cannot judge
 * (a singular or non-finite system, an iteration that does not converge, a start that
 * refine_parallelogram would refuse) gets REFINE_GENERAL and is refined by the numpy engine,
 * which gives the message.
 */

/* the columns of the refinement's own output row (the refined pose and shape go back into
 * the row of the direct solution) */
enum {
    REF_PARAMETERS = 0,       /* 21: the covariance Q of the 6 parameters (the rotation
                               * increment, the projection centre), its lower triangle row
                               * by row: Q00, Q10, Q11, Q20, ... */
    REF_CORNERS = 21,         /* 12: p_i = R^T (X_i - X0), the corners in the photo frame */
    REF_ROTATION = 33,        /* 9: R, row-major */
    REF_SECOND_FOUND = 42,    /* 1.0 where a distinct second minimum was found */
    REF_ITERATIONS = 43,      /* Gauss-Newton iterations of the first minimum */
    N_REF = 44
};

/* the columns of the second minimum's row, in a table of its own that the refinement
 * writes only where REF_SECOND_FOUND is 1 (a near-affine view: few rows), so that the
 * pages of the others are never touched */
enum {
    SECOND_MODEL = 0,     /* 12 */
    SECOND_ROTATION = 12, /* 9 */
    SECOND_CENTRE = 21,   /* 3 */
    SECOND_RMS = 24,      /* its RMS residual, photo units (its angles: from the rotation,
                           * when read, _result_parts) */
    N_SECOND = 25
};

/* The output covariances (the model points, the distance ratios, the width/height ratio,
 * the angle, the projection centre, omega-phi-kappa) are J Q J^T of the row's Q, computed
 * by covariances() when they are first read (_kernel_covariance), not in refine(): 168 MB
 * for 100,000 problems, mostly never read, against the 34 numbers a row that give them. */
enum { COV_MODEL = 0, COV_DISTANCES = 1, COV_RATIO = 2, COV_ANGLE = 3, COV_CENTRE = 4,
       COV_OPK = 5, N_COV = 6 };
static const int COV_SIZE[N_COV] = {12, 4, 1, 1, 3, 3}; /* each is COV_SIZE^2 numbers */

enum { REFINE_OK = 0, REFINE_SKIPPED = 1, REFINE_GENERAL = 2 };

/* the constants of _refinement_engine (passed in from Python: one source) */
typedef struct {
    int max_iterations, second_iterations;
    double step_tolerance, rcond, max_step, near_affine_rms;
} Settings;

typedef struct {
    double X[4][3]; /* the object points */
    double obs[8];  /* the observed photo coordinates x1, y1, ..., y4 */
    double c, sigma, w; /* principal distance; sigma of a coordinate and w = 1 / sigma */
    double scale[6];/* of each unknown for the trust region: 1 rad, the object distance */
} Resection;

typedef struct {
    double R[3][3], X0[3];
} Pose;

/* p_i = R^T (X_i - X0): the corners in the photo camera frame (corner_coordinates) */
static void camera_corners(const Resection *q, const Pose *s, double p[4][3]) {
    for (int i = 0; i < 4; i++) {
        double d0 = q->X[i][0] - s->X0[0], d1 = q->X[i][1] - s->X0[1];
        double d2 = q->X[i][2] - s->X0[2];
        for (int k = 0; k < 3; k++) p[i][k] = d0 * s->R[0][k] + d1 * s->R[1][k] + d2 * s->R[2][k];
    }
}

/* collinearity: x = -c p_x / p_z, y = -c p_y / p_z (project) */
static void project4(const double p[4][3], double c, double xy[8]) {
    for (int i = 0; i < 4; i++) {
        xy[2 * i] = -c * p[i][0] / p[i][2];
        xy[2 * i + 1] = -c * p[i][1] / p[i][2];
    }
}

static void unit_normal(const double p[4][3], double n[3]) {
    double e1[3], e2[3];
    for (int k = 0; k < 3; k++) {
        e1[k] = p[1][k] - p[0][k];
        e2[k] = p[3][k] - p[0][k];
    }
    cross3(e1, e2, n);
    double norm = sqrt(dot3(n, n));
    for (int k = 0; k < 3; k++) n[k] = n[k] / norm;
}

/* The weighted normal equations N = J^T J, g = J^T r of the resection at p (jacobian: rows
 * g_x = f (1, 0, -u_x), g_y = f (0, 1, -u_y) with f = -c / p_z, u = p_xy / p_z; the rotation
 * columns g x p, the projection-centre columns -R g). */
static void normal_equations(const Resection *q, const Pose *s, const double p[4][3],
                             double N[6][6], double g[6]) {
    double J[8][6], r[8], xy[8];
    project4(p, q->c, xy);
    for (int i = 0; i < 4; i++) {
        double px = p[i][0], py = p[i][1], pz = p[i][2];
        double f = -q->c / pz, ux = px / pz, uy = py / pz;
        double *jx = J[2 * i], *jy = J[2 * i + 1];
        jx[0] = f * ux * py, jx[1] = -f * (ux * px + pz), jx[2] = f * py;
        jy[0] = f * (pz + uy * py), jy[1] = -f * uy * px, jy[2] = -f * px;
        for (int j = 0; j < 3; j++) {
            jx[3 + j] = -(f * (s->R[j][0] - ux * s->R[j][2]));
            jy[3 + j] = -(f * (s->R[j][1] - uy * s->R[j][2]));
        }
    }
    for (int o = 0; o < 8; o++) {
        for (int a = 0; a < 6; a++) J[o][a] = J[o][a] * q->w;
        r[o] = (q->obs[o] - xy[o]) * q->w;
    }
    for (int a = 0; a < 6; a++) {
        for (int b = 0; b <= a; b++) {
            double t = 0.0;
            for (int o = 0; o < 8; o++) t += J[o][a] * J[o][b];
            N[a][b] = N[b][a] = t;
        }
        double t = 0.0;
        for (int o = 0; o < 8; o++) t += J[o][a] * r[o];
        g[a] = t;
    }
}

/* Jacobi scaling (equilibration): S_a = 1 / sqrt(N_aa), and A = S N S */
static void equilibrate(const double N[6][6], double S[6], double A[6][6]) {
    for (int a = 0; a < 6; a++) S[a] = 1.0 / sqrt(N[a][a] > 0 ? N[a][a] : 1.0);
    for (int a = 0; a < 6; a++)
        for (int b = 0; b < 6; b++) A[a][b] = N[a][b] * S[a] * S[b];
}

/* The Cholesky factor C (A = C C^T) of the symmetric positive definite A (the equilibrated
 * normal matrix; numpy's engine solves it by LU, the same solution to rounding), with the
 * reciprocals of its diagonal (multiplications instead of the divisions of the dependent
 * substitutions); 0 when a pivot is not positive or not finite (the numpy engine then
 * decides). */
typedef struct {
    double C[6][6], r[6];
} Cholesky;

static int cholesky6(const double A[6][6], Cholesky *F) {
    for (int j = 0; j < 6; j++) {
        double d = A[j][j];
        for (int k = 0; k < j; k++) d -= F->C[j][k] * F->C[j][k];
        if (!(d > 0) || !isfinite(d)) return 0;
        F->C[j][j] = sqrt(d);
        F->r[j] = 1.0 / F->C[j][j];
        for (int i = j + 1; i < 6; i++) {
            double t = A[i][j];
            for (int k = 0; k < j; k++) t -= F->C[i][k] * F->C[j][k];
            F->C[i][j] = t * F->r[j];
        }
    }
    return 1;
}

/* b <- A^-1 b with A = C C^T */
static void cholesky6_solve(const Cholesky *F, double b[6]) {
    for (int i = 0; i < 6; i++) {
        for (int k = 0; k < i; k++) b[i] -= F->C[i][k] * b[k];
        b[i] = b[i] * F->r[i];
    }
    for (int i = 5; i >= 0; i--) {
        for (int k = i + 1; k < 6; k++) b[i] -= F->C[k][i] * b[k];
        b[i] = b[i] * F->r[i];
    }
}

/* A^-1 = W^T W with W = C^-1 (lower triangular) */
static void cholesky6_inverse(const Cholesky *F, double inv[6][6]) {
    double W[6][6] = {{0}};
    for (int j = 0; j < 6; j++) {
        W[j][j] = F->r[j];
        for (int i = j + 1; i < 6; i++) {
            double t = 0.0;
            for (int k = j; k < i; k++) t += F->C[i][k] * W[k][j];
            W[i][j] = -t * F->r[i];
        }
    }
    for (int a = 0; a < 6; a++)
        for (int b = 0; b <= a; b++) {
            double t = 0.0;
            for (int k = a; k < 6; k++) t += W[k][a] * W[k][b];
            inv[a][b] = inv[b][a] = t;
        }
}

/* exp([d]x) by Rodrigues' formula (_exp_rotation) */
static void exp_rotation(const double d[3], double E[3][3]) {
    double theta2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    int small = theta2 < 1e-16;
    double theta = sqrt(small ? 1.0 : theta2);
    double a = small ? 1.0 - theta2 / 6.0 : sin(theta) / theta;
    double b = small ? 0.5 - theta2 / 24.0 : (1.0 - cos(theta)) / (theta * theta);
    double K[3][3] = {{0.0, -d[2], d[1]}, {d[2], 0.0, -d[0]}, {-d[1], d[0], 0.0}};
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double kk = K[i][0] * K[0][j] + K[i][1] * K[1][j] + K[i][2] * K[2][j];
            E[i][j] = ((i == j) + a * K[i][j]) + b * kk;
        }
}

static void matmul3(const double A[3][3], const double B[3][3], double C[3][3]) {
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) C[i][j] = A[i][0] * B[0][j] + A[i][1] * B[1][j] + A[i][2] * B[2][j];
}

/* What an iteration ended with. */
typedef struct {
    int iterations, done, gave_up, diverged, general;
} Run;

/* Gauss-Newton on one problem (solve_group): at most `max_iterations` steps, each limited
 * to a trust region of max_step of each unknown's scale, until the largest relative step is
 * below step_tolerance. With `avoid` (the search for the second minimum) the problem is
 * given up when its plane normal comes back within 1e-4 rad of `avoid` or a corner goes
 * behind the camera. */
static void gauss_newton(const Resection *q, Pose *s, const Settings *cfg, int max_iterations,
                         const double *avoid, Run *run) {
    memset(run, 0, sizeof *run);
    const double cos_back = cos(1e-4);
    for (int it = 0; it < max_iterations; it++) {
        double p[4][3], N[6][6], g[6], S[6], A[6][6], step[6], rel = 0.0;
        Cholesky C;
        camera_corners(q, s, p);
        normal_equations(q, s, p, N, g);
        equilibrate(N, S, A);
        if (!cholesky6(A, &C)) { /* numpy: NaN steps, or a singular system solved by pinv */
            run->general = 1;
            return;
        }
        for (int a = 0; a < 6; a++) step[a] = g[a] * S[a];
        cholesky6_solve(&C, step);
        for (int a = 0; a < 6; a++) {
            step[a] = step[a] * S[a];
            if (!isfinite(step[a])) {
                run->general = 1;
                return;
            }
            double r = fabs(step[a] / q->scale[a]);
            rel = r > rel ? r : rel;
        }
        double limit = cfg->max_step / larger(rel, 1e-300);
        double factor = limit < 1.0 ? limit : 1.0;
        for (int a = 0; a < 6; a++) step[a] = step[a] * factor;
        double E[3][3], R[3][3];
        exp_rotation(step, E);
        matmul3(s->R, E, R);
        memcpy(s->R, R, sizeof R);
        for (int k = 0; k < 3; k++) s->X0[k] = s->X0[k] + step[3 + k];
        run->iterations++;
        run->done = rel < cfg->step_tolerance;
        int finite = 1;
        for (int k = 0; k < 9; k++) finite = finite && isfinite(s->R[k / 3][k % 3]);
        for (int k = 0; k < 3; k++) finite = finite && isfinite(s->X0[k]);
        if (!finite) {
            run->diverged = 2; /* DIVERGED[2]: a parameter became infinite or NaN */
            run->done = 1;
        }
        if (avoid) {
            double pn[4][3], n[3];
            camera_corners(q, s, pn);
            unit_normal(pn, n);
            int lost = dot3(n, avoid) > cos_back;
            for (int i = 0; i < 4; i++) lost = lost || !(pn[i][2] < 0);
            if (lost) run->done = run->gave_up = 1;
        }
        if (run->done) return;
    }
}

/* At the solution (_inverse_at): the corners p, the adjusted photo coordinates and the
 * parameter covariance Q = (J^T P J)^-1, through the equilibrated matrix; 0 when it is
 * singular (1-norm condition above 1 / rcond) or the corners are not all in front. */
static int covariance_at(const Resection *q, const Pose *s, const Settings *cfg, double p[4][3],
                         double xy[8], double Q[6][6]) {
    double N[6][6], g[6], S[6], A[6][6], inv[6][6];
    Cholesky C;
    camera_corners(q, s, p);
    project4(p, q->c, xy);
    normal_equations(q, s, p, N, g);
    equilibrate(N, S, A);
    if (!cholesky6(A, &C)) return 0;
    cholesky6_inverse(&C, inv);
    double norm_a = 0.0, norm_inv = 0.0; /* 1-norms: the largest column sums */
    for (int j = 0; j < 6; j++) {
        double ca = 0.0, ci = 0.0;
        for (int i = 0; i < 6; i++) {
            ca += fabs(A[i][j]);
            ci += fabs(inv[i][j]);
        }
        norm_a = larger(norm_a, ca);
        norm_inv = larger(norm_inv, ci);
    }
    double cond = norm_a * norm_inv;
    if (!(isfinite(cond) && cond < 1.0 / cfg->rcond)) return 0;
    int front = 1;
    for (int i = 0; i < 4; i++)
        for (int k = 0; k < 3; k++) front = front && isfinite(p[i][k]);
    for (int i = 0; i < 4; i++) front = front && p[i][2] < 0;
    for (int a = 0; a < 6; a++)
        for (int b = 0; b < 6; b++) Q[a][b] = inv[a][b] * S[a] * S[b];
    return front;
}

/* omega, phi, kappa in radians of a rotation (_opk) */
static void opk_radians(const double R[3][3], double out[3]) {
    double r02 = R[0][2] < -1.0 ? -1.0 : R[0][2] > 1.0 ? 1.0 : R[0][2];
    out[1] = arcsin(r02);
    out[0] = arctan2(-R[1][2], R[2][2]);
    out[2] = arctan2(-R[0][1], R[0][0]);
    if (hypot(R[0][0], R[0][1]) < 1e-12) {
        out[0] = arctan2(R[2][1], R[1][1]);
        out[2] = 0.0;
    }
}

/* Python's float % (numpy.remainder): the sign of the divisor */
static double py_mod(double a, double b) {
    double m = fmod(a, b);
    if (m != 0.0) {
        if ((b < 0) != (m < 0)) m += b;
    } else {
        m = copysign(0.0, b);
    }
    return m;
}

/* d(omega, phi, kappa)/d(rotation increment) in degrees (Jopk, 3 x 6 with zero centre
 * columns) of R exp([d]x) at d = 0. The numpy engine takes central differences of 1e-6
 * rad, whose rounding error is about 1e-10 of the result; here the derivative itself:
 * dR/dd_k = R [e_k]x, and phi = asin(R02), omega = atan2(-R12, R22), kappa =
 * atan2(-R01, R00) differentiated. At the gimbal lock (|cos phi| < 1e-12, omega and kappa
 * not separable) the central differences of the engine. */
static void opk_jacobian(const double R[3][3], double Jopk[3 * 6]) {
    const double deg = 180.0 / M_PI;
    memset(Jopk, 0, 3 * 6 * sizeof(double));
    if (hypot(R[0][0], R[0][1]) < 1e-12 || !(fabs(R[0][2]) < 1.0)) {
        const double h = 1e-6;
        for (int k = 0; k < 3; k++) {
            double d[3] = {0.0, 0.0, 0.0}, E[3][3], Rk[3][3], plus[3], minus[3];
            d[k] = h;
            exp_rotation(d, E);
            matmul3(R, E, Rk);
            opk_radians(Rk, plus);
            d[k] = -h;
            exp_rotation(d, E);
            matmul3(R, E, Rk);
            opk_radians(Rk, minus);
            for (int angle = 0; angle < 3; angle++) {
                double diff = py_mod(plus[angle] - minus[angle] + M_PI, 2.0 * M_PI) - M_PI;
                Jopk[6 * angle + k] = diff / (2.0 * h) * deg;
            }
        }
        return;
    }
    double w = R[1][2] * R[1][2] + R[2][2] * R[2][2], v = R[0][1] * R[0][1] + R[0][0] * R[0][0];
    double cphi = sqrt(1.0 - R[0][2] * R[0][2]);
    for (int k = 0; k < 3; k++) {
        /* dR = R [e_k]x: column j of [e_k]x is e_k x e_j */
        double dR[3][3];
        for (int i = 0; i < 3; i++) {
            double r0 = R[i][0], r1 = R[i][1], r2 = R[i][2];
            double row[3][3] = {{0.0, r2, -r1}, {-r2, 0.0, r0}, {r1, -r0, 0.0}};
            for (int j = 0; j < 3; j++) dR[i][j] = row[k][j];
        }
        Jopk[k] = (-dR[1][2] * R[2][2] + R[1][2] * dR[2][2]) / w * deg;
        Jopk[6 + k] = dR[0][2] / cphi * deg;
        Jopk[12 + k] = (-dR[0][1] * R[0][0] + R[0][1] * dR[0][0]) / v * deg;
    }
}

/* The reflected start of the second minimum (flip_state, object frame): the plane normal
 * reflected about the line of sight to the centroid, the corners rotated about it. */
static void flipped_pose(const Pose *s, const double p[4][3], Pose *f) {
    double centroid[3], v[3], n1[3], n2[3], axis[3];
    for (int k = 0; k < 3; k++) centroid[k] = (((p[0][k] + p[1][k]) + p[2][k]) + p[3][k]) / 4.0;
    double len = sqrt(dot3(centroid, centroid));
    for (int k = 0; k < 3; k++) v[k] = centroid[k] / len;
    unit_normal(p, n1);
    double nv = dot3(n1, v);
    for (int k = 0; k < 3; k++) n2[k] = 2.0 * nv * v[k] - n1[k];
    cross3(n1, n2, axis);
    double sin_t = sqrt(dot3(axis, axis));
    double angle = arctan2(sin_t, dot3(n1, n2)), d[3], Rf[3][3], Rft[3][3], shift[3];
    for (int k = 0; k < 3; k++) d[k] = axis[k] / (sin_t > 0 ? sin_t : 1.0) * angle;
    exp_rotation(d, Rf);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) Rft[i][j] = Rf[j][i];
    matmul3(s->R, Rft, f->R);
    for (int i = 0; i < 3; i++)
        shift[i] = centroid[i] - (Rf[0][i] * centroid[0] + Rf[1][i] * centroid[1] +
                                  Rf[2][i] * centroid[2]);
    for (int i = 0; i < 3; i++)
        f->X0[i] = s->X0[i] + (s->R[i][0] * shift[0] + s->R[i][1] * shift[1] +
                               s->R[i][2] * shift[2]);
}

static double rms8(const double a[8], const double b[8]) {
    double t = 0.0;
    for (int o = 0; o < 8; o++) t += (a[o] - b[o]) * (a[o] - b[o]);
    return sqrt(t / 8.0);
}

/* The second minimum of the planar ambiguity (_second_minimum): *found 1.0 and its row in
 * o, or *found 0.0 (o untouched: no distinct second minimum); 0 if the numpy
 * engine must decide. */
static int second_minimum(const Resection *q, const Pose *first, const double p[4][3],
                          const Settings *cfg, double *found, double o[N_SECOND]) {
    *found = 0.0;
    Pose s;
    double p2[4][3], xy2[8];
    flipped_pose(first, p, &s);
    camera_corners(q, &s, p2);
    project4(p2, q->c, xy2);
    if (!(rms8(xy2, q->obs) / q->sigma <= cfg->near_affine_rms)) return 1; /* not near-affine */
    double avoid[3], Q[6][6], normal[3];
    unit_normal(p, avoid);
    Run run;
    gauss_newton(q, &s, cfg, cfg->second_iterations, avoid, &run);
    if (run.general) return 0;
    int regular = covariance_at(q, &s, cfg, p2, xy2, Q);
    if (!(run.done && !run.gave_up && regular && !run.diverged)) return 1;
    unit_normal(p2, normal);
    double cos_n = dot3(avoid, normal);
    cos_n = cos_n < -1.0 ? -1.0 : cos_n > 1.0 ? 1.0 : cos_n;
    if (!(acos(cos_n) > 1e-6)) return 1;
    double d1 = sqrt(dot3(p2[0], p2[0]));
    *found = 1.0;
    for (int i = 0; i < 4; i++)
        for (int k = 0; k < 3; k++) o[SECOND_MODEL + 3 * i + k] = p2[i][k] / d1;
    for (int k = 0; k < 9; k++) o[SECOND_ROTATION + k] = s.R[k / 3][k % 3];
    for (int k = 0; k < 3; k++) o[SECOND_CENTRE + k] = s.X0[k];
    o[SECOND_RMS] = rms8(xy2, q->obs);
    return 1;
}

/* A start that refine_parallelogram accepts: a finite rotation (orthonormal within 1e-6,
 * det > 0, as check_rotation_matrix), centre and positive scale, every model corner in
 * front of the camera (z < 0). */
static int usable_start(const double *row) {
    const double *R = row + OUT_ROTATION;
    int ok = isfinite(row[OUT_SCALE]) && row[OUT_SCALE] > 0;
    for (int k = 0; k < 3; k++) ok = ok && isfinite(row[OUT_CENTRE + k]);
    for (int k = 0; k < 9; k++) ok = ok && isfinite(R[k]);
    for (int i = 0; i < 4; i++) ok = ok && row[OUT_MODEL + 3 * i + 2] < 0;
    if (!ok) return 0;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double t = R[3 * i] * R[3 * j] + R[3 * i + 1] * R[3 * j + 1] + R[3 * i + 2] * R[3 * j + 2];
            if (fabs(t - (i == j)) > 1e-6) return 0;
        }
    double det = R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6]) +
                 R[2] * (R[3] * R[7] - R[4] * R[6]);
    return det >= 0;
}

/* ------------------------------------------------ the refinement of L problems in lock step */
/*
 * The first minimum, its covariance and the outputs of the refinement for a block of L
 * problems at once, every stage a loop over the lanes (vectorised as solve_block is): the
 * formulas of gauss_newton and covariance_at above, lane by lane; the output covariances
 * (the numpy engine's output_covariances) later, from what refine() keeps, by covariances().
 * A lane whose Gauss-Newton has stopped keeps its state while the others go on, so each
 * problem takes exactly its own iterations and its bits do not depend on its neighbours.
 * The rare search for the second minimum (a near-affine view) stays one problem at a time.
 */
#define LANES for (int j = 0; j < L; j++)

/* The arguments of refine() (see refine_doc). */
typedef struct {
    const double *xy, *c, *sigma, *obj;
    Py_ssize_t obj_stride;
    const signed char *todo;
    double *table, *extra, *second;
    signed char *codes;
    const Settings *cfg;
    int stream; /* the extra rows by streaming stores (a large batch) */
} RefineBatch;

/* The state of the lanes of a block. */
typedef struct {
    double X[4][3][L], obs[8][L], c[L], w[L], length[L];
    double R[3][3][L], X0[3][L];
} Lanes;

/* p_i = R^T (X_i - X0) per lane (camera_corners) */
STAGE void lanes_corners(const Lanes *b, double p[4][3][L]) {
    for (int i = 0; i < 4; i++) LANES {
            double d0 = b->X[i][0][j] - b->X0[0][j], d1 = b->X[i][1][j] - b->X0[1][j];
            double d2 = b->X[i][2][j] - b->X0[2][j];
            for (int k = 0; k < 3; k++)
                p[i][k][j] = d0 * b->R[0][k][j] + d1 * b->R[1][k][j] + d2 * b->R[2][k][j];
        }
}

/* The lower triangle of N = J^T J and g = J^T r per lane (normal_equations), J and r
 * weighted by 1 / sigma, or not (`weighted` 0: the Gauss-Newton step N^-1 g does not depend
 * on a weight common to the 8 observations, and a constant 0 leaves its products out) */
STAGE void lanes_normal(const Lanes *b, const double p[4][3][L], int weighted,
                        double N[6][6][L], double g[6][L]) {
    double J[8][6][L], r[8][L];
    for (int i = 0; i < 4; i++) LANES {
            double px = p[i][0][j], py = p[i][1][j], pz = p[i][2][j], c = b->c[j];
            double w = weighted ? b->w[j] : 1.0;
            double iz = 1.0 / pz, f = -c * iz, ux = px * iz, uy = py * iz;
            J[2 * i][0][j] = (f * ux * py) * w;
            J[2 * i][1][j] = (-f * (ux * px + pz)) * w;
            J[2 * i][2][j] = (f * py) * w;
            J[2 * i + 1][0][j] = (f * (pz + uy * py)) * w;
            J[2 * i + 1][1][j] = (-f * uy * px) * w;
            J[2 * i + 1][2][j] = (-f * px) * w;
            for (int k = 0; k < 3; k++) {
                J[2 * i][3 + k][j] = (-(f * (b->R[k][0][j] - ux * b->R[k][2][j]))) * w;
                J[2 * i + 1][3 + k][j] = (-(f * (b->R[k][1][j] - uy * b->R[k][2][j]))) * w;
            }
            r[2 * i][j] = (b->obs[2 * i][j] - f * px) * w;
            r[2 * i + 1][j] = (b->obs[2 * i + 1][j] - f * py) * w;
        }
    /* the sums over the 8 observations written out, so that each stays in a register */
#define SUM8(u, v)                                                                         \
    (((((((u(0) * v(0) + u(1) * v(1)) + u(2) * v(2)) + u(3) * v(3)) + u(4) * v(4)) +          \
       u(5) * v(5)) + u(6) * v(6)) + u(7) * v(7))
#define JA(o) J[o][a][j]
#define JE(o) J[o][e][j]
#define RO(o) r[o][j]
    for (int a = 0; a < 6; a++) {
        for (int e = 0; e <= a; e++) LANES N[a][e][j] = SUM8(JA, JE);
        LANES g[a][j] = SUM8(JA, RO);
    }
#undef JA
#undef JE
#undef RO
}

/* S_a = 1 / sqrt(N_aa) and the lower triangle of A = S N S (equilibrate) */
STAGE void lanes_equilibrate(const double N[6][6][L], double S[6][L], double A[6][6][L]) {
    for (int a = 0; a < 6; a++) LANES S[a][j] = 1.0 / sqrt(N[a][a][j] > 0 ? N[a][a][j] : 1.0);
    for (int a = 0; a < 6; a++)
        for (int e = 0; e <= a; e++) LANES A[a][e][j] = N[a][e][j] * S[a][j] * S[e][j];
}

/* The Cholesky factor of the lower triangle of A per lane (cholesky6), ok[j] = 0 where a
 * pivot is not positive or not finite (its lane's factor is then meaningless) */
STAGE void lanes_cholesky(const double A[6][6][L], double C[6][6][L], double rd[6][L],
                          int ok[L]) {
    LANES ok[j] = 1;
    for (int q = 0; q < 6; q++) {
        double d[L];
        LANES d[j] = A[q][q][j];
        for (int k = 0; k < q; k++) LANES d[j] -= C[q][k][j] * C[q][k][j];
        LANES {
            ok[j] = ok[j] & (d[j] > 0) & is_finite(d[j]);
            C[q][q][j] = sqrt(d[j] > 0 ? d[j] : 1.0);
            rd[q][j] = 1.0 / C[q][q][j];
        }
        for (int i = q + 1; i < 6; i++) {
            double t[L];
            LANES t[j] = A[i][q][j];
            for (int k = 0; k < q; k++) LANES t[j] -= C[i][k][j] * C[q][k][j];
            LANES C[i][q][j] = t[j] * rd[q][j];
        }
    }
}

/* The factors L (unit lower triangle, below the diagonal) and 1 / D of A = L D L^T per lane,
 * ok[j] = 0 where a pivot D is not positive or not finite: Cholesky without its square
 * roots, for the Gauss-Newton step, which needs no triangular factor of its own */
STAGE void lanes_ldl(const double A[6][6][L], double Lf[6][6][L], double rD[6][L], int ok[L]) {
    double T[6][6][L]; /* T[i][k] = L[i][k] D[k] */
    LANES ok[j] = 1;
    for (int q = 0; q < 6; q++) {
        double d[L];
        LANES d[j] = A[q][q][j];
        for (int k = 0; k < q; k++) LANES d[j] -= T[q][k][j] * Lf[q][k][j];
        LANES {
            ok[j] = ok[j] & (d[j] > 0) & is_finite(d[j]);
            rD[q][j] = 1.0 / (d[j] > 0 ? d[j] : 1.0);
        }
        for (int i = q + 1; i < 6; i++) {
            double t[L];
            LANES t[j] = A[i][q][j];
            for (int k = 0; k < q; k++) LANES t[j] -= T[i][k][j] * Lf[q][k][j];
            LANES {
                T[i][q][j] = t[j];
                Lf[i][q][j] = t[j] * rD[q][j];
            }
        }
    }
}

/* b <- A^-1 b from lanes_ldl's factors */
STAGE void lanes_ldl_solve(const double Lf[6][6][L], const double rD[6][L], double b[6][L]) {
    for (int i = 0; i < 6; i++)
        for (int k = 0; k < i; k++) LANES b[i][j] -= Lf[i][k][j] * b[k][j];
    for (int i = 0; i < 6; i++) LANES b[i][j] = b[i][j] * rD[i][j];
    for (int i = 5; i >= 0; i--)
        for (int k = i + 1; k < 6; k++) LANES b[i][j] -= Lf[k][i][j] * b[k][j];
}

/* sin(t)/t and (1 - cos t)/t^2 as series in t2 = t^2: their Taylor polynomials to t^12,
 * whose first omitted terms are below 3e-19 for t2 <= 0.2 (a step of the trust region turns
 * by at most 0.2 sqrt(3) rad); a larger turn is computed by libm in its lane */
STAGE void lanes_rodrigues(const double t2[L], double sa[L], double sb[L]) {
    LANES {
        double t = t2[j];
        sa[j] = 1.0 - t * (1.0 / 6 - t * (1.0 / 120 - t * (1.0 / 5040 - t * (1.0 / 362880 -
                t * (1.0 / 39916800 - t * (1.0 / 6227020800.0))))));
        sb[j] = 0.5 - t * (1.0 / 24 - t * (1.0 / 720 - t * (1.0 / 40320 - t * (1.0 / 3628800 -
                t * (1.0 / 479001600 - t * (1.0 / 87178291200.0))))));
    }
    for (int j = 0; j < L; j++)
        if (!(t2[j] <= 0.2)) {
            double t = sqrt(t2[j]);
            sa[j] = sin(t) / t;
            sb[j] = (1.0 - cos(t)) / t2[j];
        }
}

/* What the Gauss-Newton of each lane ended with (Run, per lane) */
typedef struct {
    int iterations[L], done[L], diverged[L], general[L];
} LaneRun;

/* Gauss-Newton of the lanes `live` (gauss_newton without `avoid`): each lane steps until its
 * largest relative step is below step_tolerance, for at most max_iterations steps. The step
 * solves N d = g by N = L D L^T of N itself, not by the Cholesky factor of the equilibrated
 * S N S as the numpy engine (and gauss_newton) do: the rounding errors of these
 * factorisations do not depend on a diagonal scaling (van der Sluis), so the steps agree to
 * rounding, and every iteration saves the equilibration's 21 products and 6 square roots and
 * the factor's 6 square roots (79 -> 69 ms a 100,000 problems; on 80,000 random problems the
 * same codes, iterations and second minima, the poses within 4e-14). The condition test at
 * the solution (lanes_covariance) keeps the equilibrated matrix and its Cholesky factor. */
STAGE void lanes_gauss_newton(Lanes *b, const int live[L], const Settings *cfg, LaneRun *run) {
    int act[L];
    LANES {
        act[j] = live[j];
        run->iterations[j] = run->done[j] = run->diverged[j] = run->general[j] = 0;
    }
    for (int it = 0; it < cfg->max_iterations; it++) {
        int any = 0;
        LANES any |= act[j];
        if (!any) break;
        double p[4][3][L], N[6][6][L], Lf[6][6][L], rD[6][L];
        double step[6][L], rel[L], t2[L], sa[L], sb[L];
        int ok[L];
        lanes_corners(b, p);
        lanes_normal(b, p, 0, N, step); /* step = g, then N^-1 g */
        lanes_ldl(N, Lf, rD, ok);
        lanes_ldl_solve(Lf, rD, step);
        LANES {
            double r = 0.0;
            int finite = 1;
            for (int a = 0; a < 6; a++) {
                double s = step[a][j];
                finite &= is_finite(s);
                double q = fabs(s / (a < 3 ? 1.0 : b->length[j]));
                r = q > r ? q : r;
                step[a][j] = s;
            }
            int broken = act[j] & !(ok[j] & finite); /* numpy: NaN steps, or pinv */
            run->general[j] |= broken;
            act[j] &= !broken;
            rel[j] = r;
            double limit = cfg->max_step / larger(r, 1e-300);
            double factor = limit < 1.0 ? limit : 1.0;
            for (int a = 0; a < 6; a++) step[a][j] = act[j] ? step[a][j] * factor : 0.0;
            t2[j] = step[0][j] * step[0][j] + step[1][j] * step[1][j] + step[2][j] * step[2][j];
        }
        lanes_rodrigues(t2, sa, sb);
        LANES {
            double d[3] = {step[0][j], step[1][j], step[2][j]};
            double K[3][3] = {{0.0, -d[2], d[1]}, {d[2], 0.0, -d[0]}, {-d[1], d[0], 0.0}};
            double E[3][3], Rn[3][3];
            for (int r = 0; r < 3; r++)
                for (int s = 0; s < 3; s++) {
                    double kk = K[r][0] * K[0][s] + K[r][1] * K[1][s] + K[r][2] * K[2][s];
                    E[r][s] = ((r == s) + sa[j] * K[r][s]) + sb[j] * kk;
                }
            int finite = 1;
            for (int r = 0; r < 3; r++)
                for (int s = 0; s < 3; s++) {
                    Rn[r][s] = b->R[r][0][j] * E[0][s] + b->R[r][1][j] * E[1][s] +
                               b->R[r][2][j] * E[2][s];
                    finite &= is_finite(Rn[r][s]);
                }
            double Xn[3];
            for (int k = 0; k < 3; k++) {
                Xn[k] = b->X0[k][j] + step[3 + k][j];
                finite &= is_finite(Xn[k]);
            }
            int a = act[j];
            for (int r = 0; r < 3; r++)
                for (int s = 0; s < 3; s++) b->R[r][s][j] = a ? Rn[r][s] : b->R[r][s][j];
            for (int k = 0; k < 3; k++) b->X0[k][j] = a ? Xn[k] : b->X0[k][j];
            run->iterations[j] += a;
            int done = (rel[j] < cfg->step_tolerance) | !finite;
            run->done[j] = a ? done : run->done[j];
            run->diverged[j] = a & !finite ? 2 : run->diverged[j]; /* DIVERGED[2] */
            act[j] = a & !done;
        }
    }
}

/* At the solution of each lane (covariance_at): the corners p and the parameter covariance
 * Q (lower triangle and mirror); regular[j] = 0 where the equilibrated matrix is singular
 * (1-norm condition above 1 / rcond) or a corner is not in front. */
STAGE void lanes_covariance(const Lanes *b, const Settings *cfg, double p[4][3][L],
                            double Q[6][6][L], int regular[L]) {
    double N[6][6][L], g[6][L], S[6][L], A[6][6][L], C[6][6][L], rd[6][L], W[6][6][L];
    lanes_corners(b, p);
    lanes_normal(b, p, 1, N, g);
    lanes_equilibrate(N, S, A);
    lanes_cholesky(A, C, rd, regular);
    for (int q = 0; q < 6; q++) {
        LANES W[q][q][j] = rd[q][j];
        for (int i = q + 1; i < 6; i++) {
            double t[L];
            LANES t[j] = C[i][q][j] * W[q][q][j];
            for (int k = q + 1; k < i; k++) LANES t[j] += C[i][k][j] * W[k][q][j];
            LANES W[i][q][j] = -t[j] * rd[i][j];
        }
    }
    for (int a = 0; a < 6; a++)
        for (int e = 0; e <= a; e++) {
            double t[L];
            LANES t[j] = W[a][a][j] * W[a][e][j];
            for (int k = a + 1; k < 6; k++) LANES t[j] += W[k][a][j] * W[k][e][j];
            LANES Q[a][e][j] = t[j]; /* the inverse of A, for now */
        }
    LANES { /* the inner loops unrolled, so that gcc vectorises the loop over the lanes */
        double norm_a = 0.0, norm_inv = 0.0; /* 1-norms: the largest column sums */
#pragma GCC unroll 6
        for (int q = 0; q < 6; q++) {
            double ca = 0.0, ci = 0.0;
#pragma GCC unroll 6
            for (int i = 0; i < 6; i++) {
                ca += fabs(i >= q ? A[i][q][j] : A[q][i][j]);
                ci += fabs(i >= q ? Q[i][q][j] : Q[q][i][j]);
            }
            norm_a = larger(norm_a, ca);
            norm_inv = larger(norm_inv, ci);
        }
        double cond = norm_a * norm_inv;
        int front = is_finite(cond) & (cond < 1.0 / cfg->rcond);
#pragma GCC unroll 4
        for (int i = 0; i < 4; i++)
            front &= is_finite(p[i][0][j]) & is_finite(p[i][1][j]) & is_finite(p[i][2][j]) &
                     (p[i][2][j] < 0);
        regular[j] &= front;
    }
    for (int a = 0; a < 6; a++)
        for (int e = 0; e <= a; e++) LANES {
                double q = Q[a][e][j] * S[a][j] * S[e][j];
                Q[a][e][j] = q;
                Q[e][a][j] = q;
            }
}

/* cov = Jo Q Jo^T per lane for an output Jacobian Jo (k x 6) into out (k x k, row-major) */
STAGE void lanes_propagate(const double (*Jo)[6][L], int k, const double Q[6][6][L],
                           double (*out)[L]) {
    double T[12][6][L];
#define SUM6(u, v)                                                                         \
    (((((u(0) * v(0) + u(1) * v(1)) + u(2) * v(2)) + u(3) * v(3)) + u(4) * v(4)) + u(5) * v(5))
#define JI(a) Jo[i][a][j]
#define QE(a) Q[a][e][j]
#define TI(e) T[i][e][j]
#define JQ(e) Jo[q][e][j]
    for (int i = 0; i < k; i++)
        for (int e = 0; e < 6; e++) LANES T[i][e][j] = SUM6(JI, QE);
    for (int i = 0; i < k; i++)
        for (int q = i; q < k; q++) LANES out[k * i + q][j] = out[k * q + i][j] = SUM6(TI, JQ);
#undef JI
#undef QE
#undef TI
#undef JQ
}

/* d(omega, phi, kappa)/d(rotation increment) in degrees per lane (opk_jacobian; a lane at
 * the gimbal lock by the central differences of opk_jacobian itself) */
STAGE void lanes_opk_jacobian(const Lanes *b, double Jopk[3][6][L]) {
    const double deg = 180.0 / M_PI;
    int lock[L], any = 0;
    LANES {
        double r00 = b->R[0][0][j], r01 = b->R[0][1][j], r02 = b->R[0][2][j];
        double r12 = b->R[1][2][j], r22 = b->R[2][2][j];
        lock[j] = (sqrt(r00 * r00 + r01 * r01) < 1e-12) | !(fabs(r02) < 1.0);
        any |= lock[j];
        double w = r12 * r12 + r22 * r22, v = r01 * r01 + r00 * r00;
        double cphi = sqrt(1.0 - r02 * r02);
        for (int k = 0; k < 3; k++) {
            /* dR = R [e_k]x, of which rows 0..2 columns 0..2 as needed */
            double d02 = k == 0 ? -r01 : k == 1 ? r00 : 0.0;
            double d12 = k == 0 ? -b->R[1][1][j] : k == 1 ? b->R[1][0][j] : 0.0;
            double d22 = k == 0 ? -b->R[2][1][j] : k == 1 ? b->R[2][0][j] : 0.0;
            double d01 = k == 0 ? r02 : k == 1 ? 0.0 : -r00;
            double d00 = k == 0 ? 0.0 : k == 1 ? -r02 : r01;
            Jopk[0][k][j] = (-d12 * r22 + r12 * d22) / w * deg;
            Jopk[1][k][j] = d02 / cphi * deg;
            Jopk[2][k][j] = (-d01 * r00 + r01 * d00) / v * deg;
            for (int a = 0; a < 3; a++) Jopk[a][3 + k][j] = 0.0;
        }
    }
    if (!any) return;
    for (int j = 0; j < L; j++)
        if (lock[j]) {
            double R[3][3], J1[3 * 6];
            for (int k = 0; k < 9; k++) R[k / 3][k % 3] = b->R[k / 3][k % 3][j];
            opk_jacobian(R, J1);
            for (int a = 0; a < 3; a++)
                for (int e = 0; e < 6; e++) Jopk[a][e][j] = J1[6 * a + e];
        }
}

/* The Jacobians of the model points p / |p1| (eq. 5) and of the distance ratios (eq. 4)
 * with respect to the 6 parameters, per lane */
STAGE void lanes_shape_jacobians(const Lanes *b, const double p[4][3][L], double Jm[12][6][L],
                                 double Jd[4][6][L]) {
    LANES { /* the inner loops unrolled, so that gcc vectorises the loop over the lanes */
        double dist[4], dd[4][6], dp[4][3][6];
#pragma GCC unroll 4
        for (int i = 0; i < 4; i++) {
            double px = p[i][0][j], py = p[i][1][j], pz = p[i][2][j];
            double K[3][3] = {{0.0, -pz, py}, {pz, 0.0, -px}, {-py, px, 0.0}};
#pragma GCC unroll 3
            for (int k = 0; k < 3; k++)
#pragma GCC unroll 3
                for (int a = 0; a < 3; a++) {
                    dp[i][k][a] = K[k][a];
                    dp[i][k][3 + a] = -b->R[a][k][j];
                }
            dist[i] = sqrt(px * px + py * py + pz * pz);
#pragma GCC unroll 6
            for (int a = 0; a < 6; a++)
                dd[i][a] = (px * dp[i][0][a] + py * dp[i][1][a] + pz * dp[i][2][a]) / dist[i];
        }
        double d1 = dist[0];
#pragma GCC unroll 4
        for (int i = 0; i < 4; i++)
#pragma GCC unroll 6
            for (int a = 0; a < 6; a++) {
#pragma GCC unroll 3
                for (int k = 0; k < 3; k++)
                    Jm[3 * i + k][a][j] = dp[i][k][a] / d1 - p[i][k][j] * (dd[0][a] / (d1 * d1));
                Jd[i][a][j] = dd[i][a] / d1 - (dist[i] / (d1 * d1)) * dd[0][a];
            }
    }
}

/* The output covariances of the set `wanted` (bit k for COV_k) per lane from the corners
 * p, the rotation in b and the parameter covariance Q, into cov[k] (COV_SIZE[k]^2 rows,
 * row-major; cov[k] unused where bit k is not set); the model points' and the distances'
 * Jacobians are computed once for both */
STAGE void lanes_output_covariances(const Lanes *b, const double p[4][3][L],
                                    const double Q[6][6][L], int wanted,
                                    double (*const cov[N_COV])[L]) {
    if (wanted & ((1 << COV_MODEL) | (1 << COV_DISTANCES))) {
        double Jm[12][6][L], Jd[4][6][L];
        lanes_shape_jacobians(b, p, Jm, Jd);
        if (wanted & (1 << COV_MODEL))
            lanes_propagate((const double (*)[6][L])Jm, 12, Q, cov[COV_MODEL]);
        if (wanted & (1 << COV_DISTANCES))
            lanes_propagate((const double (*)[6][L])Jd, 4, Q, cov[COV_DISTANCES]);
    }
    if (wanted & (1 << COV_OPK)) {
        double Jopk[3][6][L];
        lanes_opk_jacobian(b, Jopk);
        lanes_propagate((const double (*)[6][L])Jopk, 3, Q, cov[COV_OPK]);
    }
    if (wanted & (1 << COV_CENTRE))
        for (int i = 0; i < 3; i++)
            for (int q = 0; q < 3; q++) LANES cov[COV_CENTRE][3 * i + q][j] = Q[3 + i][3 + q][j];
    /* the ratio and the angle: the object points fix them */
    if (wanted & (1 << COV_RATIO)) LANES cov[COV_RATIO][0][j] = 0.0;
    if (wanted & (1 << COV_ANGLE)) LANES cov[COV_ANGLE][0][j] = 0.0;
}

/* What refine() keeps of the covariances per lane: Q's lower triangle, the corners and the
 * rotation (the REF_PARAMETERS, REF_CORNERS and REF_ROTATION columns) */
STAGE void lanes_covariance_inputs(const Lanes *b, const double p[4][3][L],
                                   const double Q[6][6][L], double head[REF_SECOND_FOUND][L]) {
    for (int a = 0; a < 6; a++)
        for (int e = 0; e <= a; e++) LANES head[REF_PARAMETERS + a * (a + 1) / 2 + e][j] = Q[a][e][j];
    for (int i = 0; i < 4; i++)
        for (int k = 0; k < 3; k++) LANES head[REF_CORNERS + 3 * i + k][j] = p[i][k][j];
    for (int r = 0; r < 3; r++)
        for (int k = 0; k < 3; k++) LANES head[REF_ROTATION + 3 * r + k][j] = b->R[r][k][j];
}

/* The refined model, distances, ratio (eq. 17), angle (eq. 18), pose and scale per lane
 * (the refined solution over the direct one: refine_stage._store), into out (N_OUT rows) */
STAGE void lanes_refined_row(const Lanes *b, const double p[4][3][L], double out[N_OUT][L]) {
    const double deg = 180.0 / M_PI;
    LANES {
        double d1 = sqrt(p[0][0][j] * p[0][0][j] + p[0][1][j] * p[0][1][j] +
                         p[0][2][j] * p[0][2][j]);
        double m[4][3], dist[4], e1[3], e2[3];
        for (int i = 0; i < 4; i++) {
            for (int k = 0; k < 3; k++) m[i][k] = p[i][k][j] / d1;
            dist[i] = sqrt(m[i][0] * m[i][0] + m[i][1] * m[i][1] + m[i][2] * m[i][2]);
        }
        for (int k = 0; k < 3; k++) {
            e1[k] = m[1][k] - m[0][k];
            e2[k] = m[3][k] - m[0][k];
        }
        double n1 = sqrt(dot3(e1, e1)), n2 = sqrt(dot3(e2, e2));
        double cos_a = dot3(e1, e2) / (n1 * n2);
        cos_a = cos_a < -1.0 ? -1.0 : cos_a > 1.0 ? 1.0 : cos_a;
        for (int i = 0; i < 4; i++) {
            for (int k = 0; k < 3; k++) out[OUT_MODEL + 3 * i + k][j] = m[i][k] / dist[0];
            out[OUT_DISTANCES + i][j] = dist[i] / dist[0];
        }
        out[OUT_RATIO][j] = n1 / n2;
        /* acos(cos_a) as atan2(sin, cos) */
        out[OUT_ANGLE_DEG][j] = arctan2(sqrt((1.0 - cos_a) * (1.0 + cos_a)), cos_a) * deg;
        for (int k = 0; k < 9; k++) out[OUT_ROTATION + k][j] = b->R[k / 3][k % 3][j];
        for (int k = 0; k < 3; k++) out[OUT_CENTRE + k][j] = b->X0[k][j];
        out[OUT_SCALE][j] = d1;
    }
}

/* The RMS reprojection error of the reflected start of the second minimum per lane
 * (flipped_pose, then camera_corners, project4 and rms8): the rotation about the axis
 * n1 x n2 by Rodrigues' formula with the sine and cosine of the angle themselves (|n1 x n2|
 * and n1 . n2), which agrees with flipped_pose to rounding; it only decides which lanes are
 * clearly not near-affine, the others go through second_minimum itself. */
STAGE void lanes_flipped_rms(const Lanes *b, const double p[4][3][L], double rms[L]) {
    LANES {
        double cen[3], v[3], e1[3], e2[3], n1[3], n2[3], ax[3];
        for (int k = 0; k < 3; k++) {
            cen[k] = (((p[0][k][j] + p[1][k][j]) + p[2][k][j]) + p[3][k][j]) / 4.0;
            e1[k] = p[1][k][j] - p[0][k][j];
            e2[k] = p[3][k][j] - p[0][k][j];
        }
        double len = sqrt(dot3(cen, cen));
        for (int k = 0; k < 3; k++) v[k] = cen[k] / len;
        cross3(e1, e2, n1);
        double nn = sqrt(dot3(n1, n1));
        for (int k = 0; k < 3; k++) n1[k] = n1[k] / nn;
        double nv = dot3(n1, v);
        for (int k = 0; k < 3; k++) n2[k] = 2.0 * nv * v[k] - n1[k];
        cross3(n1, n2, ax);
        double sin_t = sqrt(dot3(ax, ax)), cos_t = dot3(n1, n2);
        double u[3], Rf[3][3];
        for (int k = 0; k < 3; k++) u[k] = ax[k] / (sin_t > 0 ? sin_t : 1.0);
        double K[3][3] = {{0.0, -u[2], u[1]}, {u[2], 0.0, -u[0]}, {-u[1], u[0], 0.0}};
        for (int r = 0; r < 3; r++)
            for (int s = 0; s < 3; s++) {
                double kk = K[r][0] * K[0][s] + K[r][1] * K[1][s] + K[r][2] * K[2][s];
                Rf[r][s] = ((r == s) + sin_t * K[r][s]) + (1.0 - cos_t) * kk;
            }
        double R2[3][3], shift[3], X02[3];
        for (int r = 0; r < 3; r++)
            for (int s = 0; s < 3; s++)
                R2[r][s] = b->R[r][0][j] * Rf[s][0] + b->R[r][1][j] * Rf[s][1] +
                           b->R[r][2][j] * Rf[s][2];
        for (int i = 0; i < 3; i++)
            shift[i] = cen[i] - (Rf[0][i] * cen[0] + Rf[1][i] * cen[1] + Rf[2][i] * cen[2]);
        for (int i = 0; i < 3; i++)
            X02[i] = b->X0[i][j] + (b->R[i][0][j] * shift[0] + b->R[i][1][j] * shift[1] +
                                    b->R[i][2][j] * shift[2]);
        double t = 0.0;
        for (int i = 0; i < 4; i++) {
            double d0 = b->X[i][0][j] - X02[0], d1 = b->X[i][1][j] - X02[1];
            double d2 = b->X[i][2][j] - X02[2], q[3];
            for (int k = 0; k < 3; k++) q[k] = d0 * R2[0][k] + d1 * R2[1][k] + d2 * R2[2][k];
            double ex = -b->c[j] * q[0] / q[2] - b->obs[2 * i][j];
            double ey = -b->c[j] * q[1] / q[2] - b->obs[2 * i + 1][j];
            t += ex * ex + ey * ey;
        }
        rms[j] = sqrt(t / 8.0);
    }
}

/* Refine problems first..first+m-1 of the batch (m <= L) from their direct solutions in
 * `table`: REFINE_OK with the refined row and its `extra` row, or REFINE_GENERAL with the
 * row untouched, or REFINE_SKIPPED where todo is 0: Gauss-Newton, the covariance at the
 * solution (kept with the corners and the rotation, from which covariances() makes the
 * output covariances) and the refined row in lanes, then per problem the second
 * minimum where the view is near-affine and the copy of its rows. Compiled twice as
 * solve_block, but for x86-64-v3 (AVX2 with fused multiply-adds: 8 % less time) and the
 * baseline; a machine always runs the same one, so the bits do not depend on the batch. */
__attribute__((target_clones("arch=x86-64-v3", "default")))
static void refine_block(const RefineBatch *B, Py_ssize_t first, int m) {
    Lanes b;
    int live[L], regular[L], fill = -1;
    for (int j = 0; j < L; j++) {
        Py_ssize_t i = first + j;
        const double *row = B->table + i * N_OUT;
        live[j] = j < m && B->todo[i] && usable_start(row);
        if (live[j] && fill < 0) fill = j;
        if (j < m) B->codes[i] = B->todo[i] ? REFINE_GENERAL : REFINE_SKIPPED;
    }
    if (fill < 0) return;
    for (int j = 0; j < L; j++) {
        Py_ssize_t i = first + (live[j] ? j : fill); /* a dead lane computes a live problem */
        const double *row = B->table + i * N_OUT, *obj = B->obj + B->obj_stride * i;
        for (int k = 0; k < 12; k++) b.X[k / 3][k % 3][j] = obj[k];
        for (int k = 0; k < 8; k++) b.obs[k][j] = B->xy[8 * i + k];
        b.c[j] = B->c[i];
        b.w[j] = 1.0 / B->sigma[i];
        const double *m0 = row + OUT_MODEL;
        b.length[j] = row[OUT_SCALE] * sqrt(m0[0] * m0[0] + m0[1] * m0[1] + m0[2] * m0[2]);
        for (int k = 0; k < 9; k++) b.R[k / 3][k % 3][j] = row[OUT_ROTATION + k];
        for (int k = 0; k < 3; k++) b.X0[k][j] = row[OUT_CENTRE + k];
    }
    LaneRun run;
    lanes_gauss_newton(&b, live, B->cfg, &run);
    double p[4][3][L], Q[6][6][L], head[REF_SECOND_FOUND][L], out[N_OUT][L], rms[L];
    lanes_covariance(&b, B->cfg, p, Q, regular);
    int any = 0;
    LANES {
        live[j] &= (!run.general[j]) & run.done[j] & (!run.diverged[j]) & regular[j];
        any |= live[j];
    }
    if (!any) return;
    lanes_covariance_inputs(&b, p, Q, head);
    lanes_refined_row(&b, p, out);
    lanes_flipped_rms(&b, p, rms);
    LANES { /* a shape that is not finite (two object points on one another): the numpy
             * engine and the finite check of the result decide */
        int finite = 1;
#pragma GCC unroll 20
        for (int k = OUT_DISTANCES; k <= OUT_ANGLE_DEG; k++) finite &= is_finite(out[k][j]);
        live[j] &= finite;
    }
    for (int j = 0; j < m; j++) {
        if (!live[j]) continue;
        Py_ssize_t i = first + j;
        double found = 0.0, sec[N_SECOND], *row = B->table + i * N_OUT;
        if (!(rms[j] * b.w[j] > B->cfg->near_affine_rms * (1.0 + 1e-9))) {
            Resection q;
            Pose s;
            double pj[4][3];
            for (int k = 0; k < 12; k++) {
                q.X[k / 3][k % 3] = b.X[k / 3][k % 3][j];
                pj[k / 3][k % 3] = p[k / 3][k % 3][j];
            }
            for (int k = 0; k < 8; k++) q.obs[k] = b.obs[k][j];
            q.c = b.c[j], q.sigma = B->sigma[i], q.w = b.w[j];
            for (int a = 0; a < 6; a++) q.scale[a] = a < 3 ? 1.0 : b.length[j];
            for (int k = 0; k < 9; k++) s.R[k / 3][k % 3] = b.R[k / 3][k % 3][j];
            for (int k = 0; k < 3; k++) s.X0[k] = b.X0[k][j];
            if (!second_minimum(&q, &s, pj, B->cfg, &found, sec)) continue;
        }
        double tail[N_REF - REF_SECOND_FOUND] = {found, run.iterations[j]};
        double *dst = B->extra + i * N_REF;
        if (B->stream) { /* the covariances' inputs straight from the lanes, then the tail */
            stream_lane(&head[0][0], j, dst, REF_SECOND_FOUND);
            stream_rows(tail, dst + REF_SECOND_FOUND, N_REF - REF_SECOND_FOUND);
        } else {
            for (int k = 0; k < REF_SECOND_FOUND; k++) dst[k] = head[k][j];
            for (int k = REF_SECOND_FOUND; k < N_REF; k++) dst[k] = tail[k - REF_SECOND_FOUND];
        }
        if (found == 1.0) memcpy(B->second + i * N_SECOND, sec, sizeof sec);
        for (int k = OUT_DISTANCES; k < N_OUT; k++) row[k] = out[k][j];
        B->codes[i] = REFINE_OK;
    }
}

/* The output covariances of the set `wanted` (bit k for COV_k) of rows first..first+m-1
 * (m <= L) of the refinement's rows `extra` into their rows of out[k] (COV_SIZE[k]^2
 * each): lanes_output_covariances of the Q, corners and rotation that refine_block kept, so
 * the same numbers as computed there; NaN for a row that refine() did not finish (its Q is
 * NaN). Compiled twice as refine_block. */
__attribute__((target_clones("arch=x86-64-v3", "default")))
static void covariance_block(const double *extra, int wanted, double *const out[N_COV],
                             Py_ssize_t first, int m, int stream) {
    Lanes b;
    double p[4][3][L], Q[6][6][L], model[144][L], distances[16][L], ratio[1][L], angle[1][L];
    double centre[9][L], opk[9][L];
    double (*const cov[N_COV])[L] = {model, distances, ratio, angle, centre, opk};
    int live[L], fill = -1;
    for (int j = 0; j < L; j++) {
        live[j] = j < m && is_finite(extra[(first + j) * N_REF + REF_PARAMETERS]);
        if (live[j] && fill < 0) fill = j;
    }
    for (int k = 0; k < N_COV; k++) {
        if (!(wanted & (1 << k))) continue;
        int width = COV_SIZE[k] * COV_SIZE[k];
        for (int j = 0; j < m; j++)
            if (!live[j])
                for (int e = 0; e < width; e++) out[k][(first + j) * width + e] = NAN;
    }
    if (fill < 0) return;
    int corners = wanted & ((1 << COV_MODEL) | (1 << COV_DISTANCES));
    int rotation = corners || (wanted & (1 << COV_OPK));
    int parameters = wanted & ~((1 << COV_RATIO) | (1 << COV_ANGLE));
    for (int j = 0; j < L; j++) { /* what `wanted` needs; a dead lane computes a live row */
        const double *row = extra + (first + (live[j] ? j : fill)) * N_REF;
        if (parameters)
            for (int a = 0; a < 6; a++)
                for (int e = 0; e <= a; e++)
                    Q[a][e][j] = Q[e][a][j] = row[REF_PARAMETERS + a * (a + 1) / 2 + e];
        if (corners)
            for (int k = 0; k < 12; k++) p[k / 3][k % 3][j] = row[REF_CORNERS + k];
        if (rotation)
            for (int k = 0; k < 9; k++) b.R[k / 3][k % 3][j] = row[REF_ROTATION + k];
    }
    lanes_output_covariances(&b, p, Q, wanted, cov);
    for (int k = 0; k < N_COV; k++) {
        if (!(wanted & (1 << k))) continue;
        int width = COV_SIZE[k] * COV_SIZE[k];
        for (int j = 0; j < m; j++) {
            if (!live[j]) continue;
            double *dst = out[k] + (first + j) * width;
            if (stream && width >= 16) /* whole cache lines, mostly; a narrow row plainly */
                stream_lane(&cov[k][0][0], j, dst, width);
            else
                for (int e = 0; e < width; e++) dst[e] = cov[k][e][j];
        }
    }
}

/* A C-contiguous buffer of `count` items of the struct format `format` ("d" float64, "b"
 * int8), or -1 with a ValueError. */
static int get_buffer(PyObject *obj, Py_buffer *view, Py_ssize_t count, const char *format,
                      int writable, const char *name) {
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0) return -1;
    if (view->format == NULL || strcmp(view->format, format) != 0 ||
        view->len != count * view->itemsize) {
        PyErr_Format(PyExc_ValueError, "solve: %s must hold %zd items of format %s", name,
                     count, format);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

PyDoc_STRVAR(solve_doc,
             "solve(xy, c, sigma, obj, obj_stride, validate_only, test, impose, alpha,\n"
             "      collinear_tolerance, out, codes, adjusted[, known])\n\n"
             "Solve n problems. xy (n, 8), c (n,), sigma (n,): float64, C-contiguous; obj:\n"
             "None, (12,) with obj_stride 0, or (n, 12) with obj_stride 12. Writes out (n, N_OUT)\n"
             "float64 (the OUT_* columns), codes (n,) int8 (a CODE_* per problem) and, unless\n"
             "None, adjusted (n, 8) float64: the corners that step 1 used, and known (n,) int8:\n"
             "an OBJECT_* per problem (with obj_stride 12 only).");

static PyObject *solve(PyObject *Py_UNUSED(self), PyObject *args) {
    PyObject *xy_o, *c_o, *sigma_o, *obj_o, *out_o, *codes_o, *adjusted_o, *known_o = Py_None;
    Py_ssize_t obj_stride;
    int validate_only, test, impose;
    double alpha, tolerance;
    if (!PyArg_ParseTuple(args, "OOOOnpppddOOO|O", &xy_o, &c_o, &sigma_o, &obj_o, &obj_stride,
                          &validate_only, &test, &impose, &alpha, &tolerance, &out_o, &codes_o,
                          &adjusted_o, &known_o))
        return NULL;
    if (obj_stride != 0 && obj_stride != 12) {
        PyErr_SetString(PyExc_ValueError, "solve: obj_stride must be 0 or 12");
        return NULL;
    }
    int has_known = known_o != Py_None;
    if (has_known && (obj_o == Py_None || obj_stride != 12)) {
        PyErr_SetString(PyExc_ValueError, "solve: known goes with per-problem obj (stride 12)");
        return NULL;
    }
    Py_buffer codes, xy, c, sigma, out, obj, adjusted, known;
    if (PyObject_GetBuffer(codes_o, &codes, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0)
        return NULL;
    Py_ssize_t n = codes.len;
    PyBuffer_Release(&codes);
    int has_obj = obj_o != Py_None, has_adjusted = adjusted_o != Py_None;
    PyObject *result = NULL;
    if (get_buffer(codes_o, &codes, n, "b", 1, "codes") < 0) return NULL;
    if (get_buffer(out_o, &out, n * N_OUT, "d", 1, "out") < 0) goto release_codes;
    if (get_buffer(xy_o, &xy, n * 8, "d", 0, "xy") < 0) goto release_out;
    if (get_buffer(c_o, &c, n, "d", 0, "c") < 0) goto release_xy;
    if (get_buffer(sigma_o, &sigma, n, "d", 0, "sigma") < 0) goto release_c;
    if (has_obj && get_buffer(obj_o, &obj, obj_stride ? n * 12 : 12, "d", 0, "obj") < 0)
        goto release_sigma;
    if (has_adjusted && get_buffer(adjusted_o, &adjusted, n * 8, "d", 1, "adjusted") < 0)
        goto release_obj;
    if (has_known && get_buffer(known_o, &known, n, "b", 1, "known") < 0) goto release_adjusted;
    Batch B = {
        .xy = xy.buf,
        .c = c.buf,
        .sigma = sigma.buf,
        .obj = has_obj ? obj.buf : NULL,
        .obj_stride = obj_stride,
        .validate_only = validate_only,
        .test = test,
        .impose = impose,
        .has_obj = has_obj,
        .alpha = alpha,
        .collinear_tolerance = tolerance,
        .out = out.buf,
        .codes = codes.buf,
        .adjusted = has_adjusted ? adjusted.buf : NULL,
        .known = has_known ? known.buf : NULL,
        .stream = n >= STREAM_ROWS,
    };
    Py_BEGIN_ALLOW_THREADS;
    static const double FILLER_OBJECT[12] = {0, 0, 0, 2, 0, 0, 2, 2, 0, 0, 2, 0};
    object_frame(FILLER_OBJECT, &B.filler);
    if (has_obj && obj_stride == 0) {
        object_frame(B.obj, &B.shared);
        B.shared_known = 1;
        for (int k = 0; k < 12; k++) B.shared_known = B.shared_known && isfinite(B.obj[k]);
        for (int j = 0; j < L; j++) lane_of_frame(&B.shared, &B.shared_lanes, j);
    }
    FrameCache cache = {.valid = 0};
    for (Py_ssize_t i = 0; i < n; i += L)
        solve_block(&B, &cache, i, n - i < L ? (int)(n - i) : L);
    stream_done();
    Py_END_ALLOW_THREADS;
    result = Py_None;
    Py_INCREF(result);
    if (has_known) PyBuffer_Release(&known);
release_adjusted:
    if (has_adjusted) PyBuffer_Release(&adjusted);
release_obj:
    if (has_obj) PyBuffer_Release(&obj);
release_sigma:
    PyBuffer_Release(&sigma);
release_c:
    PyBuffer_Release(&c);
release_xy:
    PyBuffer_Release(&xy);
release_out:
    PyBuffer_Release(&out);
release_codes:
    PyBuffer_Release(&codes);
    return result;
}

PyDoc_STRVAR(refine_doc,
             "refine(xy, c, sigma, obj, obj_stride, todo, table, extra, second, codes,\n"
             "       max_iterations, second_iterations, step_tolerance, rcond, max_step,\n"
             "       near_affine_rms)\n\n"
             "Refine the problems i with todo[i] != 0 from their direct solution in table\n"
             "(n, N_OUT), which receives the refined pose and shape. xy (n, 8), c (n,), sigma\n"
             "(n,): float64; obj (12,) with obj_stride 0 or (n, 12) with obj_stride 12, every\n"
             "coordinate known; todo, codes (n,) int8. Writes extra (n, N_REF) (the REF_*\n"
             "columns, NaN where not refined), the SECOND_* columns of second (n, N_SECOND)\n"
             "only where REF_SECOND_FOUND is 1, and a REFINE_* code per problem.");

static PyObject *refine(PyObject *Py_UNUSED(self), PyObject *args) {
    PyObject *xy_o, *c_o, *sigma_o, *obj_o, *todo_o, *table_o, *extra_o, *second_o, *codes_o;
    Py_ssize_t obj_stride;
    Settings cfg;
    if (!PyArg_ParseTuple(args, "OOOOnOOOOOiidddd", &xy_o, &c_o, &sigma_o, &obj_o, &obj_stride,
                          &todo_o, &table_o, &extra_o, &second_o, &codes_o, &cfg.max_iterations,
                          &cfg.second_iterations, &cfg.step_tolerance, &cfg.rcond, &cfg.max_step,
                          &cfg.near_affine_rms))
        return NULL;
    if (obj_stride != 0 && obj_stride != 12) {
        PyErr_SetString(PyExc_ValueError, "refine: obj_stride must be 0 or 12");
        return NULL;
    }
    Py_buffer codes, todo, xy, c, sigma, obj, table, extra, second;
    if (PyObject_GetBuffer(codes_o, &codes, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0)
        return NULL;
    Py_ssize_t n = codes.len;
    PyBuffer_Release(&codes);
    PyObject *result = NULL;
    if (get_buffer(codes_o, &codes, n, "b", 1, "codes") < 0) return NULL;
    if (get_buffer(todo_o, &todo, n, "b", 0, "todo") < 0) goto release_codes;
    if (get_buffer(xy_o, &xy, n * 8, "d", 0, "xy") < 0) goto release_todo;
    if (get_buffer(c_o, &c, n, "d", 0, "c") < 0) goto release_xy;
    if (get_buffer(sigma_o, &sigma, n, "d", 0, "sigma") < 0) goto release_c;
    if (get_buffer(obj_o, &obj, obj_stride ? n * 12 : 12, "d", 0, "obj") < 0) goto release_sigma;
    if (get_buffer(table_o, &table, n * N_OUT, "d", 1, "table") < 0) goto release_obj;
    if (get_buffer(extra_o, &extra, n * N_REF, "d", 1, "extra") < 0) goto release_table;
    if (get_buffer(second_o, &second, n * N_SECOND, "d", 1, "second") < 0) goto release_extra;
    RefineBatch B = {xy.buf, c.buf, sigma.buf, obj.buf, obj_stride, todo.buf, table.buf,
                     extra.buf, second.buf, codes.buf, &cfg, n >= STREAM_ROWS};
    Py_BEGIN_ALLOW_THREADS;
    for (Py_ssize_t first = 0; first < n; first += L) {
        int m = n - first < L ? (int)(n - first) : L;
        refine_block(&B, first, m);
        for (Py_ssize_t i = first; i < first + m; i++) {
            if (B.codes[i] == REFINE_OK) continue;
            double *o = B.extra + i * N_REF;
            for (int k = 0; k < N_REF; k++) o[k] = NAN;
            o[REF_SECOND_FOUND] = 0.0;
        }
    }
    stream_done();
    Py_END_ALLOW_THREADS;
    result = Py_None;
    Py_INCREF(result);
    PyBuffer_Release(&second);
release_extra:
    PyBuffer_Release(&extra);
release_table:
    PyBuffer_Release(&table);
release_obj:
    PyBuffer_Release(&obj);
release_sigma:
    PyBuffer_Release(&sigma);
release_c:
    PyBuffer_Release(&c);
release_xy:
    PyBuffer_Release(&xy);
release_todo:
    PyBuffer_Release(&todo);
release_codes:
    PyBuffer_Release(&codes);
    return result;
}

PyDoc_STRVAR(covariances_doc,
             "covariances(extra, outs)\n\n"
             "The output covariances of each row of refine()'s extra (n, N_REF): outs is a\n"
             "sequence of N_COV buffers or None, indexed by COV_MODEL, COV_DISTANCES, COV_RATIO,\n"
             "COV_ANGLE, COV_CENTRE, COV_OPK; each buffer given, (n, k * k) (k = 12, 4, 1, 1, 3,\n"
             "3), receives its covariance, NaN for the rows refine() did not finish; float64,\n"
             "C-contiguous. The covariances asked for together share one pass over extra.");

static PyObject *covariances(PyObject *Py_UNUSED(self), PyObject *args) {
    PyObject *extra_o, *outs_o;
    if (!PyArg_ParseTuple(args, "OO", &extra_o, &outs_o)) return NULL;
    PyObject *outs = PySequence_Fast(outs_o, "covariances: outs must be a sequence");
    if (outs == NULL) return NULL;
    Py_buffer extra, views[N_COV];
    double *out[N_COV] = {NULL};
    int wanted = 0, got = 0;
    PyObject *result = NULL;
    if (PySequence_Fast_GET_SIZE(outs) != N_COV) {
        PyErr_SetString(PyExc_ValueError, "covariances: outs must hold N_COV items");
        goto release_outs;
    }
    if (PyObject_GetBuffer(extra_o, &extra, PyBUF_C_CONTIGUOUS) < 0) goto release_outs;
    Py_ssize_t n = extra.len / (Py_ssize_t)sizeof(double) / N_REF;
    PyBuffer_Release(&extra);
    if (get_buffer(extra_o, &extra, n * N_REF, "d", 0, "extra") < 0) goto release_outs;
    for (; got < N_COV; got++) {
        PyObject *item = PySequence_Fast_GET_ITEM(outs, got);
        if (item == Py_None) continue;
        if (get_buffer(item, &views[got], n * COV_SIZE[got] * COV_SIZE[got], "d", 1, "outs") < 0)
            goto release_views;
        out[got] = views[got].buf;
        wanted |= 1 << got;
    }
    const double *e = extra.buf;
    Py_BEGIN_ALLOW_THREADS;
    for (Py_ssize_t first = 0; first < n; first += L)
        covariance_block(e, wanted, out, first, n - first < L ? (int)(n - first) : L,
                         n >= STREAM_ROWS);
    stream_done();
    Py_END_ALLOW_THREADS;
    result = Py_None;
    Py_INCREF(result);
release_views:
    for (int k = 0; k < got; k++)
        if (out[k] != NULL) PyBuffer_Release(&views[k]);
    PyBuffer_Release(&extra);
release_outs:
    Py_DECREF(outs);
    return result;
}

PyDoc_STRVAR(finite_rows_doc,
             "finite_rows(table, first, stop, out)\n\n"
             "out[i] = the sum of table[i, first:stop] is finite (no NaN or inf among them, and\n"
             "no overflow), for the rows of table (n, width) float64 and out (n,) bool, both\n"
             "C-contiguous: one pass over the rows instead of numpy's temporaries.");

static PyObject *finite_rows(PyObject *Py_UNUSED(self), PyObject *args) {
    PyObject *table_o, *out_o;
    Py_ssize_t first, stop;
    if (!PyArg_ParseTuple(args, "OnnO", &table_o, &first, &stop, &out_o)) return NULL;
    Py_buffer table, out;
    if (PyObject_GetBuffer(out_o, &out, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0) return NULL;
    Py_ssize_t n = out.len;
    PyBuffer_Release(&out);
    if (get_buffer(out_o, &out, n, "?", 1, "out") < 0) return NULL;
    if (PyObject_GetBuffer(table_o, &table, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) {
        PyBuffer_Release(&out);
        return NULL;
    }
    Py_ssize_t width = n > 0 ? table.len / table.itemsize / n : 0;
    if (table.format == NULL || strcmp(table.format, "d") != 0 || width * n * 8 != table.len ||
        first < 0 || stop < first || stop > width) {
        PyErr_SetString(PyExc_ValueError,
                        "finite_rows: table must be (n, width) float64, 0 <= first <= stop <= width");
        PyBuffer_Release(&table);
        PyBuffer_Release(&out);
        return NULL;
    }
    const double *t = table.buf;
    char *o = out.buf;
    Py_BEGIN_ALLOW_THREADS;
    for (Py_ssize_t i = 0; i < n; i++) {
        const double *row = t + i * width;
        /* the sum is finite exactly when its terms are (NaN and inf propagate), unless
         * finite terms overflow, which is itself a solution that overflowed; four partial
         * sums, so that the additions do not wait on each other */
        double part[4] = {0.0, 0.0, 0.0, 0.0};
        for (Py_ssize_t k = first; k < stop; k++) part[(k - first) & 3] += row[k];
        o[i] = (char)is_finite((part[0] + part[1]) + (part[2] + part[3]));
    }
    Py_END_ALLOW_THREADS;
    PyBuffer_Release(&table);
    PyBuffer_Release(&out);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {{"solve", solve, METH_VARARGS, solve_doc},
                                {"refine", refine, METH_VARARGS, refine_doc},
                                {"covariances", covariances, METH_VARARGS, covariances_doc},
                                {"finite_rows", finite_rows, METH_VARARGS, finite_rows_doc},
                                {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "_direct",
    .m_doc = "The direct solution of van den Heuvel (1997), compiled.",
    .m_size = -1,
    .m_methods = methods,
};

PyMODINIT_FUNC PyInit__direct(void) {
    PyObject *m = PyModule_Create(&module);
    if (m == NULL) return NULL;
    struct {
        const char *name;
        long value;
    } constants[] = {
        {"OUT_STATISTIC", OUT_STATISTIC}, {"OUT_P_VALUE", OUT_P_VALUE},
        {"OUT_IMPOSED", OUT_IMPOSED},     {"OUT_DISTANCES", OUT_DISTANCES},
        {"OUT_MODEL", OUT_MODEL},         {"OUT_RATIO", OUT_RATIO},
        {"OUT_ANGLE_DEG", OUT_ANGLE_DEG}, {"OUT_ROTATION", OUT_ROTATION},
        {"OUT_CENTRE", OUT_CENTRE},       {"OUT_SCALE", OUT_SCALE},
        {"N_OUT", N_OUT},                 {"CODE_OK", CODE_OK},
        {"CODE_NOT_FINITE", CODE_NOT_FINITE}, {"CODE_QUADRILATERAL", CODE_QUADRILATERAL},
        {"CODE_FLAT_ANGLE", CODE_FLAT_ANGLE}, {"CODE_IMPOSE", CODE_IMPOSE},
        {"CODE_STEP1", CODE_STEP1},       {"CODE_STEP2", CODE_STEP2},
        {"OBJECT_PARTLY", OBJECT_PARTLY}, {"OBJECT_KNOWN", OBJECT_KNOWN},
        {"OBJECT_INF", OBJECT_INF},
        {"REF_PARAMETERS", REF_PARAMETERS}, {"REF_CORNERS", REF_CORNERS},
        {"REF_ROTATION", REF_ROTATION},   {"COV_MODEL", COV_MODEL},
        {"COV_DISTANCES", COV_DISTANCES}, {"COV_RATIO", COV_RATIO},
        {"COV_ANGLE", COV_ANGLE},         {"COV_CENTRE", COV_CENTRE},
        {"COV_OPK", COV_OPK},
        {"REF_SECOND_FOUND", REF_SECOND_FOUND}, {"SECOND_MODEL", SECOND_MODEL},
        {"SECOND_ROTATION", SECOND_ROTATION}, {"SECOND_CENTRE", SECOND_CENTRE},
        {"SECOND_RMS", SECOND_RMS},
        {"N_SECOND", N_SECOND},
        {"REF_ITERATIONS", REF_ITERATIONS}, {"N_REF", N_REF},
        {"REFINE_OK", REFINE_OK},         {"REFINE_SKIPPED", REFINE_SKIPPED},
        {"REFINE_GENERAL", REFINE_GENERAL},
    };
    for (size_t k = 0; k < sizeof constants / sizeof constants[0]; k++) {
        if (PyModule_AddIntConstant(m, constants[k].name, constants[k].value) < 0) {
            Py_DECREF(m);
            return NULL;
        }
    }
    return m;
}
