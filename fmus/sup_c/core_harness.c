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
 *   V <t> <inputs SUP_N_INPUTS> <expected outputs SUP_N_OUTPUTS> <CRC-32 of the expected state after>
 *                    as U, the state compared by the CRC-32 (zlib's) of its doubles' bytes (a
 *                    state of SUPERVISOR_N_STATE doubles per step in hex dominated the replay)
 *   A <state before> <tau_applied> <expected result> <expected state after> -> Supervisor__applied
 *   c, q, a: C, Q, A with the state before as a change of the previous c/q/a record's (<n> then n
 *            pairs <index> <value>; the first such record lists every value) and the state after
 *            as its CRC-32 (see V): two states of SUPERVISOR_N_STATE doubles per call in hex
 *            dominated the replay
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

/* zlib's CRC-32 (reflected, polynomial 0xEDB88320) of n bytes: Python's zlib.crc32 */
static unsigned long crc32_of(const unsigned char *p, size_t n)
{
    static unsigned long table[256];
    static int ready = 0;
    if (!ready) {
        for (unsigned long i = 0; i < 256; i++) {
            unsigned long c = i;
            for (int k = 0; k < 8; k++) c = c & 1 ? 0xEDB88320UL ^ (c >> 1) : c >> 1;
            table[i] = c;
        }
        ready = 1;
    }
    unsigned long c = 0xFFFFFFFFUL;
    for (size_t i = 0; i < n; i++) c = table[(c ^ p[i]) & 0xFF] ^ (c >> 8);
    return c ^ 0xFFFFFFFFUL;
}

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

static double cur[SUPERVISOR_N_STATE];       /* the state before of the c / q / a records */

static void read_delta(long line)
{
    const int n = (int)next();
    for (int k = 0; k < n; k++) {
        const int i = (int)next();
        const double v = next();
        if (i < 0 || i >= SUPERVISOR_N_STATE) { fprintf(stderr, "line %ld: state index %d\n", line, i); exit(2); }
        cur[i] = v;
    }
}

static void check_crc(const char *what, long line, const double *state)
{
    char *end;
    const unsigned long want = strtoul(cursor, &end, 10);
    if (end == cursor) { fprintf(stderr, "line %ld: no state CRC\n", line); exit(2); }
    cursor = end;
    const unsigned long mine = crc32_of((const unsigned char *)state, SUPERVISOR_N_STATE * sizeof(double));
    if (mine != want) {
        if (mismatches < 10)
            fprintf(stderr, "line %ld %s state: CRC C %lu, Python %lu (rerun with APVSEA_HARNESS_FULL=1 for the "
                    "differing field)\n", line, what, mine, want);
        mismatches++;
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
            CompressionReference_init(&xref, &prm, prm.control_period);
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
        case 'V':
            read_n(in, 1 + SUP_N_INPUTS); read_n(want, SUP_N_OUTPUTS);
            Supervisor_step(&full, in[0], in + 1);
            Supervisor_outputs(&full, got);
            check("step", line, got, want, SUP_N_OUTPUTS);
            Supervisor_store(&full, got + SUP_N_OUTPUTS);
            check_crc("step", line, got + SUP_N_OUTPUTS);
            break;
        case 'c': case 'q': case 'a': {
            static Supervisor part;
            const int m = kind == 'c' ? 8 : kind == 'q' ? 3 : 1;
            read_delta(line);
            read_n(in, m); read_n(want, 1);
            Supervisor_load(&part, cur);
            if (kind == 'c') got[0] = Supervisor__control(&part, in[0], in[1], in[2], in[3], in + 4);
            else if (kind == 'q') got[0] = Supervisor__readings(&part, in);
            else got[0] = Supervisor__applied(&part, in[0]);
            check(kind == 'c' ? "control" : kind == 'q' ? "readings" : "applied", line, got, want, 1);
            Supervisor_store(&part, got + 1);
            check_crc(kind == 'c' ? "control" : kind == 'q' ? "readings" : "applied", line, got + 1);
            break;
        }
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
