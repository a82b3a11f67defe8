/* Test harness of the generated supervisor core (rfdi_core_generated.h): replays a log of the
 * Python supervisor's per-sample calls and checks every result bit for bit.
 *
 * Log (text, one record per line, doubles as C99 hex floats "%a", which strtod reads exactly):
 *   P <every parameter of rfdi_fmu.settings.PARAMETERS, in order>        -> init the controllers
 *   F <phi 3x3> <g_prev 3x5> <g_now 3x5> <floor 4>                    -> Fdi_init
 *   L <z 3x5> <u_prev 5>                                              -> Fdi_load
 *   S <theta_m theta_o x tau_cmd> <expected r1..r4 a1..a4>            -> Fdi_step
 *   D <policy> <r 4> <adaptive 4> <constant 4> <expected doubt 4, cusum 4, alarms 4>
 *   R <F 2x2> <GP 2x4> <GN 2x4>                                       -> Rates (not started)
 *   r <u 4> <expected out 4>                                          -> Rates_step
 *   T <x_ref x x_rate> <expected tau>                                 -> CompressionPID_torque
 *   N <theta_o omega_o theta_ref omega_ref> <expected x_ref>          -> CompressionReference_nominal
 *   Z <theta_o omega_o> <expected x_ref>                              -> CompressionReference_zgc
 *   E <t> <expected theta_ref omega_ref>                              -> SineReference_call
 *   C <state before> <th_m th_o xs ref rates 4> <expected tau> <expected state after>
 *                                                   -> Supervisor__control (state: Supervisor_load)
 *   X <order wc period foh> <expected phi (order^2), g_prev (order), g_now (order)> -> Discretisation
 *   G <order wc period foh c0 c1 c2 samples> <expected gain>          -> Discretisation_l1_gain
 *   Q <state before> <theta_m theta_o x> <expected first newly failed sensor or -1> <state after>
 *                                                                     -> Supervisor__readings
 *   I <every parameter> <period> <expected state>                     -> Supervisor_init (then U records)
 *   U <t> <inputs SUP_N_INPUTS> <expected outputs SUP_N_OUTPUTS> <expected state after>
 *                                                                     -> Supervisor_step, Supervisor_outputs
 *   A <state before> <tau_applied> <expected result> <expected state after> -> Supervisor__applied
 * Prints "records N mismatches M" and the first few mismatches; exit status 1 on any mismatch.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "rfdi_core_generated.h"
#include "rfdi_vars_generated.h"      /* compiled here so a stale table fails the build */

static int same(double a, double b) { return memcmp(&a, &b, sizeof a) == 0; }

static char *cursor;

static double next(void)
{
    char *end;
    double v = strtod(cursor, &end);
    if (end == cursor) { fprintf(stderr, "bad number at: %.40s\n", cursor); exit(2); }
    cursor = end;
    return v;
}

static void read_n(double *out, int n) { for (int i = 0; i < n; i++) out[i] = next(); }

static long records, mismatches;

static void check(const char *what, long line, const double *got, const double *want, int n)
{
    records++;
    for (int i = 0; i < n; i++) {
        if (!same(got[i], want[i])) {
            if (mismatches < 10)
                fprintf(stderr, "line %ld %s[%d]: C %a, Python %a\n", line, what, i, got[i], want[i]);
            mismatches++;
            return;
        }
    }
}

int main(int argc, char **argv)
{
    if (argc != 2) { fprintf(stderr, "usage: %s LOG\n", argv[0]); return 2; }
    FILE *f = fopen(argv[1], "r");
    if (!f) { perror(argv[1]); return 2; }
    static char buf[1 << 18];                 /* a record: the state (SUPERVISOR_N_STATE doubles) in hex */
    static Params prm;
    static SineReference ref;
    static CompressionPID pid;
    static CompressionReference xref;
    static Fdi fdi;
    static Decision dec;
    static Rates rates;
    static Supervisor full;             /* I / U records: the whole supervisor */
    long line = 0;
    while (fgets(buf, sizeof buf, f)) {
        line++;
        char kind = buf[0];
        cursor = buf + 1;
        static double in[SUPERVISOR_N_STATE + 1024], want[SUPERVISOR_N_STATE + 1024], got[SUPERVISOR_N_STATE + 1024];
        switch (kind) {
        case 'P':
            read_n((double *)&prm, (int)(sizeof prm / sizeof(double)));
            SineReference_init(&ref, prm.ref_amplitude, prm.ref_frequency, prm.ref_ramp);
            CompressionPID_init(&pid, &prm, prm.control_period);
            CompressionReference_init(&xref, &prm);
            dec.nu = prm.cusum_drift;
            dec.doubt_limit = prm.doubt_limit;
            dec.h = prm.cusum_h;
            dec.cap = prm.cusum_cap > 0.0 ? prm.cusum_cap : INFINITY;
            break;
        case 'F': {
            double phi[3][3], gp[3][5], gn[3][5], fl[4];
            read_n(&phi[0][0], 9); read_n(&gp[0][0], 15); read_n(&gn[0][0], 15); read_n(fl, 4);
            Fdi_init(&fdi, &prm, (const double (*)[3])phi, (const double (*)[5])gp, (const double (*)[5])gn, fl);
            break;
        }
        case 'L': {
            double z[3][5], u[5];
            read_n(&z[0][0], 15); read_n(u, 5);
            Fdi_load(&fdi, (const double (*)[5])z, u);
            break;
        }
        case 'S':
            read_n(in, 4); read_n(want, 8);
            Fdi_step(&fdi, in[0], in[1], in[2], in[3], got);
            check("fdi", line, got, want, 8);
            break;
        case 'D': {
            int policy = (int)next();
            read_n(in, 12); read_n(want, 12);
            switch (policy) {
            case 0: Decision_update_0(&dec, in, in + 4, in + 8); break;
            case 1: Decision_update_1(&dec, in, in + 4, in + 8); break;
            case 2: Decision_update_2(&dec, in, in + 4, in + 8); break;
            default: Decision_update_3(&dec, in, in + 4, in + 8); break;
            }
            for (int i = 0; i < 4; i++) {
                got[i] = dec.doubt_state[i];
                got[4 + i] = dec.cusum_state[i];
                got[8 + i] = dec.alarm_state[i];
            }
            check("decision", line, got, want, 12);
            break;
        }
        case 'R':
            read_n(&rates.F[0][0], 4); read_n(&rates.GP[0][0], 8); read_n(&rates.GN[0][0], 8);
            rates.started = 0;
            break;
        case 'r':
            read_n(in, 4); read_n(want, 4);
            Rates_step(&rates, in, got);
            check("rates", line, got, want, 4);
            break;
        case 'T':
            read_n(in, 3); read_n(want, 1);
            got[0] = CompressionPID_torque(&pid, in[0], in[1], in[2]);
            check("pid", line, got, want, 1);
            break;
        case 'N':
            read_n(in, 4); read_n(want, 1);
            got[0] = CompressionReference_nominal(&xref, in[0], in[1], in[2], in[3]);
            check("nominal", line, got, want, 1);
            break;
        case 'Z':
            read_n(in, 2); read_n(want, 1);
            got[0] = CompressionReference_zgc(&xref, in[0], in[1]);
            check("zgc", line, got, want, 1);
            break;
        case 'E':
            read_n(in, 1); read_n(want, 2);
            SineReference_call(&ref, in[0], got);
            check("reference", line, got, want, 2);
            break;
        case 'C': {
            static Supervisor sup;
            const int n = SUPERVISOR_N_STATE;
            read_n(in, n + 8); read_n(want, n + 1);
            Supervisor_load(&sup, in);
            got[0] = Supervisor__control(&sup, in[n], in[n + 1], in[n + 2], in[n + 3], in + n + 4);
            Supervisor_store(&sup, got + 1);
            check("control", line, got, want, n + 1);
            break;
        }
        case 'X': {
            static Discretisation d;
            read_n(in, 4);
            const int n = (int)in[0];
            read_n(want, n * n + 2 * n);
            Discretisation_init(&d, n, in[1], in[2], (int)in[3]);
            for (int i = 0; i < n * n; i++) got[i] = d.phi[i];
            for (int i = 0; i < n; i++) { got[n * n + i] = d.g_prev[i]; got[n * n + n + i] = d.g_now[i]; }
            check("discretisation", line, got, want, n * n + 2 * n);
            break;
        }
        case 'G': {
            static Discretisation d;
            read_n(in, 8); read_n(want, 1);
            Discretisation_init(&d, (int)in[0], in[1], in[2], (int)in[3]);
            got[0] = Discretisation_l1_gain(&d, in[4], in[5], in[6], (int)in[7]);
            check("l1 gain", line, got, want, 1);
            break;
        }
        case 'Q': {
            static Supervisor sup;
            const int n = SUPERVISOR_N_STATE;
            read_n(in, n + 3); read_n(want, 1 + n);
            Supervisor_load(&sup, in);
            got[0] = Supervisor__readings(&sup, in + n);
            Supervisor_store(&sup, got + 1);
            check("readings", line, got, want, 1 + n);
            break;
        }
        case 'I': {
            const int np = (int)(sizeof prm / sizeof(double));
            Params q;
            read_n((double *)&q, np); read_n(in, 1); read_n(want, SUPERVISOR_N_STATE);
            got[0] = Supervisor_init(&full, &q, in[0]);
            if (got[0] != 0.0) { fprintf(stderr, "line %ld: Supervisor_init returned %g\n", line, got[0]); mismatches++; break; }
            Supervisor_store(&full, got);
            check("init", line, got, want, SUPERVISOR_N_STATE);
            break;
        }
        case 'U':
            read_n(in, 1 + SUP_N_INPUTS); read_n(want, SUP_N_OUTPUTS + SUPERVISOR_N_STATE);
            Supervisor_step(&full, in[0], in + 1);
            Supervisor_outputs(&full, got);
            Supervisor_store(&full, got + SUP_N_OUTPUTS);
            check("step", line, got, want, SUP_N_OUTPUTS + SUPERVISOR_N_STATE);
            break;
        case 'A': {
            static Supervisor sup;
            const int n = SUPERVISOR_N_STATE;
            read_n(in, n + 1); read_n(want, n + 1);
            Supervisor_load(&sup, in);
            got[0] = Supervisor__applied(&sup, in[n]);
            Supervisor_store(&sup, got + 1);
            check("applied", line, got, want, n + 1);
            break;
        }
        default:
            fprintf(stderr, "line %ld: unknown record %c\n", line, kind);
            return 2;
        }
    }
    fclose(f);
    printf("records %ld mismatches %ld\n", records, mismatches);
    return mismatches ? 1 : 0;
}
