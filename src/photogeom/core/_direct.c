/*
 * photogeom.core._direct - the direct solution of van den Heuvel (1997) as one compiled
 * loop over a batch of problems.
 *
 * For every problem (four photo corners, a principal distance c, the sigma of the image
 * coordinates and optionally the four object points) the loop runs the same stages as
 * photogeom.orient_parallelogram with the general numpy functions of
 * photogeom.core.parallelogram and photogeom.core.parallelogram_orientation, and gives the
 * same numbers (tests/test_direct_kernel.py checks 1e-12):
 *
 *   1. the corners are finite and form a convex quadrilateral (quadrilateral_status);
 *   2. the rectangularity test of eq. (20): z = |cos| / (sigma |grad cos|) and its p-value;
 *   3. for a rectangle that passes, the minimum-norm corrections that make the angle at P1
 *      right (impose_rectangle: iterated linearisation, Anderson-accelerated);
 *   4. step 1: the distance ratios of eq. (4), the model of eq. (5) with |X_1| = 1, the
 *      width/height ratio of eq. (17) and the angle of eq. (18);
 *   5. step 2 with four known object points: the linear Cayley solution of eqs. (23)-(26)
 *      with the scale of eq. (22) iterated (Aitken-accelerated), after the pre-rotation by
 *      180 degrees that keeps the Cayley form away from its singularity (cayley_similarity);
 *   6. omega, phi, kappa of the rotation.
 *
 * Nothing here raises for bad geometry: every problem gets a code (CODE_* below) naming the
 * first stage that failed, and the caller hands those problems to the general functions,
 * which give the message. The kernel reads and writes plain float64 buffers, holds no
 * Python object while it loops and releases the GIL.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

/* the larger of two numbers (fmax is a library call at -O2) */
static inline double larger(double a, double b) { return a > b ? a : b; }

/* ---------------------------------------------------------------- the output row */
enum {
    OUT_STATISTIC = 0, /* eq. (20): |z| */
    OUT_P_VALUE = 1,
    OUT_ACCEPTED = 2,   /* 1.0 where p >= alpha */
    OUT_IMPOSED = 3,    /* 1.0 where the right angle was imposed on the corners */
    OUT_DISTANCES = 4,  /* 4 */
    OUT_MODEL = 8,      /* 12: X, Y, Z of P1..P4 */
    OUT_RATIO = 20,
    OUT_ANGLE_DEG = 21,
    OUT_ROTATION = 22,  /* 9, row-major, photo frame to object space */
    OUT_CENTRE = 31,    /* 3 */
    OUT_SCALE = 34,
    OUT_OPK_DEG = 35,   /* 3 */
    N_OUT = 38
};

enum {
    CODE_OK = 0,
    CODE_NOT_FINITE = 1,    /* NaN or inf among the corners */
    CODE_QUADRILATERAL = 2, /* collinear, self-intersecting or not convex */
    CODE_FLAT_ANGLE = 3,    /* the angle at P1 does not depend on the corners */
    CODE_IMPOSE = 4,        /* the adjustment to a right angle did not converge */
    CODE_STEP1 = 5,         /* a distance ratio not positive, or not finite */
    CODE_STEP2 = 6          /* collinear points, or the scale iteration did not settle */
};

static const double PRE_ROTATIONS[4][3] = {
    {1.0, 1.0, 1.0}, {1.0, -1.0, -1.0}, {-1.0, 1.0, -1.0}, {-1.0, -1.0, 1.0}};

/* Twice the signed areas D_m of the triangles (P_{m+1}, P_{m+2}, P_{m+3}). With the common
 * third component -c the determinants of eq. (4) are -c D_m, so C_j = D_j / D_0. */
static void triangle_dets(const double x[4], const double y[4], double D[4]) {
    for (int m = 0; m < 4; m++) {
        int a = (m + 1) % 4, b = (m + 2) % 4, e = (m + 3) % 4;
        D[m] = (x[b] - x[a]) * (y[e] - y[a]) - (x[e] - x[a]) * (y[b] - y[a]);
    }
}

/* quadrilateral_status: 0 good, else CODE_QUADRILATERAL. Centred and scaled first, as the
 * general function, so that squares of huge coordinates stay finite. */
static int quadrilateral_code(const double x0[4], const double y0[4], double tolerance) {
    double mx = (x0[0] + x0[1] + x0[2] + x0[3]) / 4.0;
    double my = (y0[0] + y0[1] + y0[2] + y0[3]) / 4.0;
    double x[4], y[4], scale = 0.0;
    for (int i = 0; i < 4; i++) {
        x[i] = x0[i] - mx;
        y[i] = y0[i] - my;
        scale = larger(scale, larger(fabs(x[i]), fabs(y[i])));
    }
    if (scale > 0) {
        double inv = 1.0 / scale;
        for (int i = 0; i < 4; i++) {
            x[i] *= inv;
            y[i] *= inv;
        }
    }
    double D[4], longest2 = 0.0;
    triangle_dets(x, y, D);
    for (int i = 0; i < 4; i++) {
        for (int j = i + 1; j < 4; j++) {
            double dx = x[i] - x[j], dy = y[i] - y[j];
            longest2 = larger(longest2, dx * dx + dy * dy);
        }
    }
    if (longest2 == 0) return CODE_QUADRILATERAL;
    int positive = 0;
    for (int m = 0; m < 4; m++) {
        if (fabs(D[m]) <= tolerance * longest2) return CODE_QUADRILATERAL; /* collinear */
        positive += D[m] > 0;
    }
    /* two of each sign: self-intersecting; one of one sign: not convex */
    return (positive == 0 || positive == 4) ? CODE_OK : CODE_QUADRILATERAL;
}

/* cos of the angle at P1 (eqs. 4, 5, 18) and its gradient with respect to x_i, y_i by
 * reverse-mode differentiation (parallelogram._cos_angle_gradient). */
static double cos_angle_gradient(const double x[4], const double y[4], double c, double gx[4],
                                 double gy[4]) {
    double D[4];
    triangle_dets(x, y, D);
    double C1 = D[1] / D[0], C3 = D[3] / D[0];
    double ux = C1 * x[1] - x[0], uy = C1 * y[1] - y[0];
    double vx = C3 * x[3] - x[0], vy = C3 * y[3] - y[0];
    double du = c * (C1 - 1.0), dv = c * (C3 - 1.0);
    double uv = ux * vx + uy * vy + du * dv;
    double uu = ux * ux + uy * uy + du * du;
    double vv = vx * vx + vy * vy + dv * dv;
    double s = 1.0 / sqrt(uu * vv);
    double cosine = uv * s;
    double g_uu = -cosine / (2 * uu), g_vv = -cosine / (2 * vv);
    double ubx = s * vx + 2 * g_uu * ux, uby = s * vy + 2 * g_uu * uy;
    double vbx = s * ux + 2 * g_vv * vx, vby = s * uy + 2 * g_vv * vy;
    double dub = s * dv + 2 * g_uu * du;
    double dvb = s * du + 2 * g_vv * dv;
    gx[0] = -(ubx + vbx);
    gx[1] = C1 * ubx;
    gx[2] = 0.0;
    gx[3] = C3 * vbx;
    gy[0] = -(uby + vby);
    gy[1] = C1 * uby;
    gy[2] = 0.0;
    gy[3] = C3 * vby;
    double Cb1 = ubx * x[1] + uby * y[1] + c * dub;
    double Cb3 = vbx * x[3] + vby * y[3] + c * dvb;
    /* the adjoints of D_1, D_3 and D_0, in this order */
    const int ms[3] = {1, 3, 0};
    const double dbars[3] = {Cb1 / D[0], Cb3 / D[0], -(Cb1 * C1 + Cb3 * C3) / D[0]};
    for (int k = 0; k < 3; k++) {
        int m = ms[k], a = (m + 1) % 4, b = (m + 2) % 4, e = (m + 3) % 4;
        double dbar = dbars[k];
        gx[a] = gx[a] + dbar * (y[b] - y[e]);
        gy[a] = gy[a] + dbar * (x[e] - x[b]);
        gx[b] = gx[b] + dbar * (y[e] - y[a]);
        gy[b] = gy[b] - dbar * (x[e] - x[a]);
        gx[e] = gx[e] - dbar * (y[b] - y[a]);
        gy[e] = gy[e] + dbar * (x[b] - x[a]);
    }
    return cosine;
}

/* Eq. (20) as a test; returns 0 where the angle does not depend on the corners. */
static int rectangularity_statistic(double cosine, const double gx[4], const double gy[4],
                                    double sigma, double *z, double *p) {
    double g2 = gx[0] * gx[0] + gy[0] * gy[0];
    for (int i = 1; i < 4; i++) g2 = g2 + gx[i] * gx[i] + gy[i] * gy[i];
    double sig_w = sigma * sqrt(g2);
    int ok = sig_w > 0;
    *z = fabs(cosine) / (ok ? sig_w : 1.0);
    *p = erfc(*z / sqrt(2.0));
    return ok;
}

/* Minimum-norm corrections v making the angle at P1 right: the iterated linearisation of
 * adjustment.adjust_conditions with one condition, v_{k+1} = B_k^T (B_k v_k - g_k) /
 * (B_k B_k^T), with Anderson acceleration of depth 1. Returns 1 when the largest change of
 * v fell below tolerance times the largest coordinate. */
static int impose_rectangle(const double x[4], const double y[4], double c, double cosine,
                            double gx[4], double gy[4], double ax[4], double ay[4]) {
    const int iterations = 12;
    const double tolerance = 1e-12;
    double scale = fabs(x[0]);
    for (int i = 0; i < 4; i++) scale = larger(scale, larger(fabs(x[i]), fabs(y[i])));
    double v[8] = {0}, full[8], f[8], nxt[8], prev_full[8], prev_f[8];
    int have_prev = 0;
    for (int it = 0; it < iterations; it++) {
        double n2 = gx[0] * gx[0] + gy[0] * gy[0];
        double bv = gx[0] * v[0] + gy[0] * v[4];
        for (int i = 1; i < 4; i++) {
            n2 = n2 + gx[i] * gx[i] + gy[i] * gy[i];
            bv = bv + gx[i] * v[i] + gy[i] * v[4 + i];
        }
        double k = (bv - cosine) / n2;
        for (int i = 0; i < 4; i++) {
            full[i] = gx[i] * k;
            full[4 + i] = gy[i] * k;
        }
        double change = 0.0;
        for (int j = 0; j < 8; j++) {
            f[j] = full[j] - v[j];
            change = j ? larger(change, fabs(f[j])) : fabs(f[0]);
        }
        if (change <= tolerance * scale) { /* done: the plain step F(v) */
            for (int i = 0; i < 4; i++) {
                ax[i] = x[i] + full[i];
                ay[i] = y[i] + full[4 + i];
            }
            return 1;
        }
        memcpy(nxt, full, sizeof nxt);
        if (have_prev) {
            double dd = 0.0, dfd = 0.0;
            for (int j = 0; j < 8; j++) {
                double df = f[j] - prev_f[j];
                dd = j ? dd + df * df : df * df;
                dfd = j ? dfd + df * f[j] : df * f[j];
            }
            double gamma = dd > 0 ? dfd / dd : 0.0;
            for (int j = 0; j < 8; j++) nxt[j] = full[j] - gamma * (full[j] - prev_full[j]);
        }
        memcpy(prev_full, full, sizeof full);
        memcpy(prev_f, f, sizeof f);
        have_prev = 1;
        memcpy(v, nxt, sizeof v);
        double xv[4], yv[4];
        for (int i = 0; i < 4; i++) {
            xv[i] = x[i] + v[i];
            yv[i] = y[i] + v[4 + i];
        }
        cosine = cos_angle_gradient(xv, yv, c, gx, gy);
    }
    return 0;
}

/* Step 1: distances (eqs. 4, 5), model (eq. 5, |X_1| = 1), ratio (eq. 17), angle at P1
 * (eq. 18, radians). Returns 0 where a ratio C_i is not positive or not finite. */
static int step1(const double x[4], const double y[4], double c, double dist[4],
                 double model[12], double *ratio, double *angle) {
    double D[4], C[4], d[4];
    triangle_dets(x, y, D);
    double inv0 = 1.0 / D[0];
    for (int m = 0; m < 4; m++) C[m] = D[m] * inv0; /* eq. (4) */
    double inv1 = 1.0 / sqrt(x[0] * x[0] + y[0] * y[0] + c * c);
    for (int i = 0; i < 4; i++) d[i] = C[i] * sqrt(x[i] * x[i] + y[i] * y[i] + c * c);
    double invd = 1.0 / d[0];
    for (int i = 0; i < 4; i++) {
        dist[i] = d[i] * invd;
        model[3 * i] = C[i] * x[i] * inv1;
        model[3 * i + 1] = C[i] * y[i] * inv1;
        model[3 * i + 2] = -(C[i] * c) * inv1;
    }
    double u[3], v[3];
    for (int k = 0; k < 3; k++) {
        u[k] = model[3 + k] - model[k];
        v[k] = model[9 + k] - model[k];
    }
    double uu = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
    double vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    *ratio = sqrt(uu / vv);
    double w0 = u[1] * v[2] - u[2] * v[1], w1 = u[2] * v[0] - u[0] * v[2],
           w2 = u[0] * v[1] - u[1] * v[0];
    double cross = sqrt(w0 * w0 + w1 * w1 + w2 * w2);
    *angle = atan2(cross, u[0] * v[0] + u[1] * v[1] + u[2] * v[2]);
    return C[1] > 0 && C[2] > 0 && C[3] > 0 && isfinite(C[1] + C[2] + C[3] + *ratio);
}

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

/* One linear Cayley solution for a given scale from the moment sums S (23: Saa xx yy zz
 * xy xz yz, Sbb likewise, Sab row-major sum a_i b_j, sum |a|^2 and its inverse) of the
 * centred, pre-rotated model a and the centred object points b. With s = b + lam a and
 * d = b - lam a, the least squares of eq. (25) after eliminating w (eq. 26) is
 * (sum |s|^2 I - s s^T) q = 2 lam sum a x b. Writes the Cayley rotation (eq. 24) and
 * returns the new scale sum b.(R a) / sum |a|^2; *ok = 0 where the normal matrix is
 * singular. */
static double cayley_step(const double S[23], double lam, double R[9], int *ok) {
    double axx = S[0], ayy = S[1], azz = S[2], axy = S[3], axz = S[4], ayz = S[5];
    double bxx = S[6], byy = S[7], bzz = S[8], bxy = S[9], bxz = S[10], byz = S[11];
    const double *ab = S + 12;
    double aa = S[21], inv_aa = S[22];
    double l2 = lam * lam;
    double tr = (bxx + byy + bzz) + 2 * lam * (ab[0] + ab[4] + ab[8]) + l2 * aa;
    double mxx = tr - (bxx + 2 * lam * ab[0] + l2 * axx);
    double myy = tr - (byy + 2 * lam * ab[4] + l2 * ayy);
    double mzz = tr - (bzz + 2 * lam * ab[8] + l2 * azz);
    double mxy = -(bxy + lam * (ab[1] + ab[3]) + l2 * axy);
    double mxz = -(bxz + lam * (ab[2] + ab[6]) + l2 * axz);
    double myz = -(byz + lam * (ab[5] + ab[7]) + l2 * ayz);
    double rx = 2 * lam * (ab[5] - ab[7]);
    double ry = 2 * lam * (ab[6] - ab[2]);
    double rz = 2 * lam * (ab[1] - ab[3]);
    /* the symmetric 3x3 system by its adjugate */
    double c00 = myy * mzz - myz * myz;
    double c01 = mxz * myz - mxy * mzz;
    double c02 = mxy * myz - mxz * myy;
    double c11 = mxx * mzz - mxz * mxz;
    double c12 = mxy * mxz - mxx * myz;
    double c22 = mxx * myy - mxy * mxy;
    double det = mxx * c00 + mxy * c01 + mxz * c02;
    *ok = fabs(det) > 1e-30 * tr * tr * tr;
    double inv = 1.0 / (*ok ? det : 1.0);
    double qx = (c00 * rx + c01 * ry + c02 * rz) * inv;
    double qy = (c01 * rx + c11 * ry + c12 * rz) * inv;
    double qz = (c02 * rx + c12 * ry + c22 * rz) * inv;
    /* eq. (24): R = I + 2 (S + S^2) / (1 + q.q), S = skew(q) */
    double f = 2.0 / (1.0 + (qx * qx + qy * qy + qz * qz));
    double xx = qx * qx, yy = qy * qy, zz = qz * qz;
    double xy = qx * qy, xz = qx * qz, yz = qy * qz;
    R[0] = 1.0 - f * (yy + zz);
    R[1] = f * (xy - qz);
    R[2] = f * (xz + qy);
    R[3] = f * (xy + qz);
    R[4] = 1.0 - f * (xx + zz);
    R[5] = f * (yz - qx);
    R[6] = f * (xz - qy);
    R[7] = f * (yz + qx);
    R[8] = 1.0 - f * (xx + yy);
    double tb = R[0] * ab[0] + R[1] * ab[3] + R[2] * ab[6] + R[3] * ab[1] + R[4] * ab[4] +
                R[5] * ab[7] + R[6] * ab[2] + R[7] * ab[5] + R[8] * ab[8];
    return tb * inv_aa;
}

/* What step 2 needs of the four object points; computed once for a whole batch when all
 * problems share them. */
typedef struct {
    int bad;          /* collinear, or no edge frame */
    double mean[3];   /* of the points */
    double b[4][3];   /* the centred points */
    double bb;        /* sum |b|^2 */
    double E[3][3];   /* edge_frame */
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

/* Step 2 with 4 whole points (cayley_similarity): X = X0 + lam R model. Returns 0 where the
 * points are collinear, the rough rotation is not defined, or the scale did not settle. */
static int step2(const double model[12], const ObjectFrame *F, double R[9], double X0[3],
                 double *scale) {
    if (F->bad || collinear(model)) return 0;
    const double(*b)[3] = F->b;
    const double *mo = F->mean;
    double mm[3], a[4][3];
    for (int k = 0; k < 3; k++) mm[k] = (model[k] + model[3 + k] + model[6 + k] + model[9 + k]) / 4;
    for (int i = 0; i < 4; i++)
        for (int k = 0; k < 3; k++) a[i][k] = model[3 * i + k] - mm[k];
    double aa = dot3(a[0], a[0]), bb = F->bb;
    for (int i = 1; i < 4; i++) aa += dot3(a[i], a[i]);
    double lam = sqrt(bb / aa); /* eq. (22) */
    /* the pre-rotation from the rough R0 = E_X E_m^T: only its diagonal is needed */
    double Em[3][3], r[3];
    const double(*EX)[3] = F->E;
    edge_frame(model, Em);
    for (int i = 0; i < 3; i++)
        r[i] = EX[0][i] * Em[0][i] + EX[1][i] * Em[1][i] + EX[2][i] * Em[2][i];
    if (!isfinite(r[0] + r[1] + r[2])) return 0;
    int best = 0;
    double best_trace = r[0] + r[1] + r[2];
    for (int k = 1; k < 4; k++) {
        double t = PRE_ROTATIONS[k][0] * r[0] + PRE_ROTATIONS[k][1] * r[1] +
                   PRE_ROTATIONS[k][2] * r[2];
        if (t > best_trace) {
            best_trace = t;
            best = k;
        }
    }
    const double *sign = PRE_ROTATIONS[best];
    double ap[4][3];
    for (int i = 0; i < 4; i++)
        for (int k = 0; k < 3; k++) ap[i][k] = a[i][k] * sign[k];
    /* the moment sums of cayley_step */
    double S[23];
    const int jk[6][2] = {{0, 0}, {1, 1}, {2, 2}, {0, 1}, {0, 2}, {1, 2}};
    for (int t = 0; t < 6; t++) {
        int j = jk[t][0], k = jk[t][1];
        S[t] = ap[0][j] * ap[0][k] + ap[1][j] * ap[1][k] + ap[2][j] * ap[2][k] + ap[3][j] * ap[3][k];
        S[6 + t] = b[0][j] * b[0][k] + b[1][j] * b[1][k] + b[2][j] * b[2][k] + b[3][j] * b[3][k];
    }
    for (int j = 0; j < 3; j++)
        for (int k = 0; k < 3; k++)
            S[12 + 3 * j + k] = ap[0][j] * b[0][k] + ap[1][j] * b[1][k] + ap[2][j] * b[2][k] +
                                ap[3][j] * b[3][k];
    S[21] = S[0] + S[1] + S[2];
    S[22] = 1.0 / S[21];
    /* the scale iteration with Aitken's delta-squared extrapolation where three scales
     * converge monotonically */
    const int max_iterations = 30;
    double Rc[9], before = NAN, used = lam;
    int ok = 0, settled = 0;
    double next = cayley_step(S, lam, Rc, &ok);
    for (int it = 0; it < max_iterations; it++) {
        if (it) {
            next = cayley_step(S, lam, Rc, &ok);
            used = lam;
        }
        double old = lam, d1 = next - old, d0 = old - before; /* before: NaN at first */
        /* the ratio d1 / d0 of the last two steps in (0, 0.95), without dividing */
        int jump = ((d1 > 0 && d0 > 0) || (d1 < 0 && d0 < 0)) && fabs(d1) < 0.95 * fabs(d0);
        double nxt = next;
        if (jump) {
            double extra = next - d1 * d1 / (d1 - d0);
            if (isfinite(extra) && extra > 0)
                nxt = extra;
            else
                jump = 0;
        }
        lam = nxt;
        before = jump ? NAN : old;
        if (!(fabs(nxt - old) > 1e-13 * fabs(nxt))) {
            settled = 1;
            break;
        }
    }
    if (!(ok && settled)) return 0;
    /* R = Rc P (P diagonal); X0 = mean X - lam R mean Xm (eq. 26 with w eliminated) */
    for (int j = 0; j < 3; j++)
        for (int k = 0; k < 3; k++) R[3 * j + k] = Rc[3 * j + k] * sign[k];
    for (int j = 0; j < 3; j++)
        X0[j] = mo[j] - used * (R[3 * j] * mm[0] + R[3 * j + 1] * mm[1] + R[3 * j + 2] * mm[2]);
    *scale = lam;
    return 1;
}

/* rotation.opk_from_matrix in degrees, for a rotation by construction */
static void opk_degrees(const double R[9], double out[3]) {
    const double deg = 180.0 / M_PI;
    double phi = asin(R[2] < -1.0 ? -1.0 : R[2] > 1.0 ? 1.0 : R[2]);
    double omega = atan2(-R[5], R[8]);
    double kappa = atan2(-R[1], R[0]);
    if (sqrt(R[0] * R[0] + R[1] * R[1]) < 1e-12) { /* gimbal lock */
        omega = atan2(R[7], R[4]);
        kappa = 0.0;
    }
    out[0] = omega * deg;
    out[1] = phi * deg;
    out[2] = kappa * deg;
}

typedef struct {
    Py_ssize_t n;
    const double *xy, *c, *sigma, *obj;
    Py_ssize_t obj_stride; /* 0: one set of object points for all problems; 12: one each */
    int validate_only, test, impose, has_obj;
    double alpha, collinear_tolerance;
    double *out;
    signed char *codes; /* CODE_* per problem */
    double *adjusted;   /* NULL, or the corners used by step 1 (n, 8) */
    ObjectFrame shared; /* of obj, when obj_stride is 0 */
} Batch;

static int solve_one(const Batch *B, Py_ssize_t i) {
    double *o = B->out + i * N_OUT;
    for (int k = 0; k < N_OUT; k++) o[k] = NAN;
    o[OUT_ACCEPTED] = 0.0;
    o[OUT_IMPOSED] = 0.0;
    double x[4], y[4];
    int finite = 1;
    for (int k = 0; k < 4; k++) {
        x[k] = B->xy[8 * i + 2 * k];
        y[k] = B->xy[8 * i + 2 * k + 1];
        finite = finite && isfinite(x[k]) && isfinite(y[k]);
    }
    if (B->adjusted)
        for (int k = 0; k < 8; k++) B->adjusted[8 * i + k] = NAN;
    if (!finite) return CODE_NOT_FINITE;
    if (quadrilateral_code(x, y, B->collinear_tolerance)) return CODE_QUADRILATERAL;
    if (B->validate_only) return CODE_OK;
    double c = B->c[i], *xu = x, *yu = y, ax[4], ay[4];
    if (B->test) {
        double gx[4], gy[4], z, p;
        double cosine = cos_angle_gradient(x, y, c, gx, gy);
        if (!rectangularity_statistic(cosine, gx, gy, B->sigma[i], &z, &p)) return CODE_FLAT_ANGLE;
        o[OUT_STATISTIC] = z;
        o[OUT_P_VALUE] = p;
        o[OUT_ACCEPTED] = p >= B->alpha;
        if (B->impose && p >= B->alpha) {
            if (!impose_rectangle(x, y, c, cosine, gx, gy, ax, ay)) return CODE_IMPOSE;
            o[OUT_IMPOSED] = 1.0;
            xu = ax;
            yu = ay;
        }
    }
    if (B->adjusted)
        for (int k = 0; k < 4; k++) {
            B->adjusted[8 * i + 2 * k] = xu[k];
            B->adjusted[8 * i + 2 * k + 1] = yu[k];
        }
    double angle;
    if (!step1(xu, yu, c, o + OUT_DISTANCES, o + OUT_MODEL, o + OUT_RATIO, &angle)) {
        for (int k = OUT_DISTANCES; k <= OUT_RATIO; k++) o[k] = NAN;
        return CODE_STEP1;
    }
    o[OUT_ANGLE_DEG] = angle * (180.0 / M_PI);
    if (!B->has_obj) return CODE_OK;
    const double *obj = B->obj + B->obj_stride * i;
    for (int k = 0; k < 12; k++)
        if (!isfinite(obj[k])) return CODE_OK; /* partly known points: the general step 2 */
    ObjectFrame own;
    const ObjectFrame *F = &B->shared;
    if (B->obj_stride) {
        object_frame(obj, &own);
        F = &own;
    }
    if (!step2(o + OUT_MODEL, F, o + OUT_ROTATION, o + OUT_CENTRE, o + OUT_SCALE)) {
        for (int k = OUT_ROTATION; k < OUT_OPK_DEG; k++) o[k] = NAN;
        return CODE_STEP2;
    }
    opk_degrees(o + OUT_ROTATION, o + OUT_OPK_DEG);
    return CODE_OK;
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
             "      collinear_tolerance, out, codes, adjusted)\n\n"
             "Solve n problems. xy (n, 8), c (n,), sigma (n,): float64, C-contiguous; obj:\n"
             "None, (12,) with obj_stride 0, or (n, 12) with obj_stride 12. Writes out (n, N_OUT)\n"
             "float64 (the OUT_* columns), codes (n,) int8 (a CODE_* per problem) and, unless\n"
             "None, adjusted (n, 8) float64: the corners that step 1 used.");

static PyObject *solve(PyObject *Py_UNUSED(self), PyObject *args) {
    PyObject *xy_o, *c_o, *sigma_o, *obj_o, *out_o, *codes_o, *adjusted_o;
    Py_ssize_t obj_stride;
    int validate_only, test, impose;
    double alpha, tolerance;
    if (!PyArg_ParseTuple(args, "OOOOnpppddOOO", &xy_o, &c_o, &sigma_o, &obj_o, &obj_stride,
                          &validate_only, &test, &impose, &alpha, &tolerance, &out_o, &codes_o,
                          &adjusted_o))
        return NULL;
    if (obj_stride != 0 && obj_stride != 12) {
        PyErr_SetString(PyExc_ValueError, "solve: obj_stride must be 0 or 12");
        return NULL;
    }
    Py_buffer codes, xy, c, sigma, out, obj, adjusted;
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
    Batch B = {
        .n = n,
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
    };
    Py_BEGIN_ALLOW_THREADS;
    if (has_obj && obj_stride == 0) object_frame(B.obj, &B.shared);
    for (Py_ssize_t i = 0; i < n; i++) B.codes[i] = (signed char)solve_one(&B, i);
    Py_END_ALLOW_THREADS;
    result = Py_None;
    Py_INCREF(result);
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

static PyMethodDef methods[] = {{"solve", solve, METH_VARARGS, solve_doc},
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
        {"OUT_ACCEPTED", OUT_ACCEPTED},   {"OUT_IMPOSED", OUT_IMPOSED},
        {"OUT_DISTANCES", OUT_DISTANCES}, {"OUT_MODEL", OUT_MODEL},
        {"OUT_RATIO", OUT_RATIO},         {"OUT_ANGLE_DEG", OUT_ANGLE_DEG},
        {"OUT_ROTATION", OUT_ROTATION},   {"OUT_CENTRE", OUT_CENTRE},
        {"OUT_SCALE", OUT_SCALE},         {"OUT_OPK_DEG", OUT_OPK_DEG},
        {"N_OUT", N_OUT},                 {"CODE_OK", CODE_OK},
        {"CODE_NOT_FINITE", CODE_NOT_FINITE}, {"CODE_QUADRILATERAL", CODE_QUADRILATERAL},
        {"CODE_FLAT_ANGLE", CODE_FLAT_ANGLE}, {"CODE_IMPOSE", CODE_IMPOSE},
        {"CODE_STEP1", CODE_STEP1},       {"CODE_STEP2", CODE_STEP2},
    };
    for (size_t k = 0; k < sizeof constants / sizeof constants[0]; k++) {
        if (PyModule_AddIntConstant(m, constants[k].name, constants[k].value) < 0) {
            Py_DECREF(m);
            return NULL;
        }
    }
    return m;
}
