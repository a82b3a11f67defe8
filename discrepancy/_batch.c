/* Batched APVSEA simulation for the measured-data replay (discrepancy/apvsea.py simulate()).
 *
 * The physics is the generated sub-step of the plant (fmus/me_c/apvsea_generated.h, the same
 * bond graph and operations as plant_model/_equations_np.py); only the loop is written here:
 * every column b of the batch is one window (or one parameter set), integrated sample by
 * sample from its own initial state, with the retake of the samples in which belt 02 enters
 * or leaves its play (plant_model.plant.contact_substeps), as simulate() does in numpy.
 * Built on first use by discrepancy/kernel.py. */
#include "apvsea_generated.h"

static int contact_mode(double delta, double half) { return (delta > half) - (delta < -half); }

/* variant: V_rigid / V_backlash; B columns of L samples; P: (M, N_P) parameters, column b
 * uses row col_model[b]; X0: (N_X, B); tau: (B, L) applied torque [N m], row n held over
 * [t_n, t_n + dt); tau_h: (B, L) or NULL (then tau_h0 everywhere); out: (3, B, L) true
 * theta_m, theta_o, x.  substeps per sample; fine[col_model[b]] > substeps: the column's
 * contact sub-steps (backlash). */
void apvsea_batch(int variant, long B, long L, int substeps, const long *fine, const double *P,
                  const long *col_model, const double *X0, const double *tau, const double *tau_h,
                  double tau_h0, double dt, double *out)
{
    const SubstepFn f = SUBSTEP[variant];
    const double h = dt / substeps;
    for (long b = 0; b < B; ++b) {
        const double *p = P + col_model[b] * N_P;
        const double half = 0.5 * p[P_alpha] * p[P_backlash];
        const long nf = fine[col_model[b]];
        const double hf = dt / nf;
        double X[N_X], Xn[N_X], u[N_U] = {0.0, 0.0, 0.0, 0.0, 0.0};
        double *o0 = out + b * L, *o1 = out + (B + b) * L, *o2 = out + (2 * B + b) * L;
        for (int i = 0; i < N_X; ++i) X[i] = X0[i * B + b];
        o0[0] = X[0]; o1[0] = X[2]; o2[0] = X[4];
        for (long n = 0; n + 1 < L; ++n) {
            u[U_tau_act] = tau[b * L + n];
            u[U_tau_h] = tau_h ? tau_h[b * L + n] : tau_h0;
            if (nf > substeps) {
                const int mode = contact_mode(X[5], half);
                int switched = 0;
                for (int i = 0; i < N_X; ++i) Xn[i] = X[i];
                for (int s = 0; s < substeps; ++s) {
                    f(X, u, p, h);
                    switched |= contact_mode(X[5], half) != mode;
                }
                if (switched) {
                    for (int i = 0; i < N_X; ++i) X[i] = Xn[i];
                    for (long s = 0; s < nf; ++s) f(X, u, p, hf);
                }
            } else {
                for (int s = 0; s < substeps; ++s) f(X, u, p, h);
            }
            o0[n + 1] = X[0]; o1[n + 1] = X[2]; o2[n + 1] = X[4];
        }
    }
}

/* Batched single-axis simulation for the axis replay (discrepancy/replay.py): the loop of
 * plant_model.axis.Axis.run, operation for operation (linearly implicit trapezoidal rule,
 * input held over each sample, smooth Coulomb friction and cubic stiffness in the implicit
 * slope, play operator on the reading).  B columns of L samples; force: (B, L) delivered
 * force gain * clip(u) [N]; y0, v0, out0: (B,) true position [m], velocity [m/s], sensor
 * reading [m]; F0 offset [N]; has_cf / has_cub switch the friction (Fc, dFc [N], v_s [m/s])
 * and the cubic stiffness (k3 [N/m^3]) on; width the play [m] (0: none); out: (B, L)
 * readings; state: (3, B) final y, v, reading. */
void axis_batch(long B, long L, int substeps, double m, double c, double k, double F0,
                int has_cf, double Fc, double dFc, double v_s, int has_cub, double k3, double width,
                const double *force, const double *y0, const double *v0, const double *out0,
                double dt, double *out, double *state)
{
    const double h = dt / substeps;
    for (long b = 0; b < B; ++b) {
        double y = y0[b], v = v0[b], o = out0[b];
        double *r = out + b * L;
        const double *fb = force + b * L;
        r[0] = o;
        for (long n = 0; n + 1 < L; ++n) {
            const double fin = fb[n] - F0;
            for (int s = 0; s < substeps; ++s) {
                double f = fin - c * v - k * y;
                double C = c, K = k;
                if (has_cf) {
                    const double th = tanh(v / v_s);
                    const double fc = Fc + dFc * (double)((v > 0.0) - (v < 0.0));
                    f = f - fc * th;
                    C = C + fc * (1.0 - th * th) / v_s;
                }
                if (has_cub) {
                    f = f - k3 * pow(y, 3.0);
                    K = K + 3.0 * k3 * y * y;
                }
                const double a = f / m;
                const double hc = 0.5 * h * C / m;
                const double hk = 0.5 * h * K / m;
                const double det = 1.0 + hc + 0.5 * h * hk;
                const double dv = h * (a - hk * v) / det;
                y = y + h * ((1.0 + hc) * v + 0.5 * h * a) / det;
                v = v + dv;
            }
            if (width > 0.0) {
                const double lo = y - 0.5 * width, hi = y + 0.5 * width;
                o = o < lo ? lo : (o > hi ? hi : o);
            } else {
                o = y;
            }
            r[n + 1] = o;
        }
        state[b] = y; state[B + b] = v; state[2 * B + b] = o;
    }
}
