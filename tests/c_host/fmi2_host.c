/* A plain C FMI 2.0 co-simulation host (no Python in the process), for the
 * native FMUs' tests: loads binaries/linux64/<id>.so of an extracted FMU,
 * runs one case and prints the outputs at the end, then frees the instance.
 *
 *   fmi2_host DIR ID T_END H [--repeat N] [vr=value ...] -- vr_out ...
 *
 * Integer value references are given as vr=i:value. With --repeat N the
 * instantiate-run-free cycle is done N times (the last run's outputs are
 * printed). Communication points are i * H. Prints "vr value" lines with
 * %.17g, then "rss_kb A B": the peak resident size after 1 % of the steps
 * and at the end; exit 0 only if every call returned fmi2OK. */
#include <dlfcn.h>
#include <sys/resource.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status st, fmi2String cat,
                   fmi2String msg, ...)
{
    (void)env;
    va_list ap;
    va_start(ap, msg);
    fprintf(stderr, "[%s %d %s] ", name, (int)st, cat);
    vfprintf(stderr, msg, ap);
    fprintf(stderr, "\n");
    va_end(ap);
}

#define SYM(name) fmi2##name##TYPE *name = (fmi2##name##TYPE *)dlsym(lib, "fmi2" #name); \
    if (!name) { fprintf(stderr, "missing fmi2" #name "\n"); return 2; }
#define CHECK(call) do { if ((call) != fmi2OK) { fprintf(stderr, "%s failed\n", #call); return 3; } } while (0)

static long peak_rss_kb(void)
{
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    return ru.ru_maxrss;
}

int main(int argc, char **argv)
{
    long rss_early = 0;
    if (argc < 6) {
        fprintf(stderr, "usage: fmi2_host DIR ID T_END H [--repeat N] [vr=value ...] -- vr_out ...\n");
        return 1;
    }
    const char *dir = argv[1], *id = argv[2];
    double t_end = atof(argv[3]), H = atof(argv[4]);
    int first = 5, repeat = 1;
    if (argc > 6 && strcmp(argv[5], "--repeat") == 0) {
        repeat = atoi(argv[6]);
        first = 7;
    }
    char path[4096], uri[4200];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, id);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 2;
    }
    SYM(Instantiate) SYM(FreeInstance) SYM(SetupExperiment) SYM(EnterInitializationMode)
    SYM(ExitInitializationMode) SYM(SetReal) SYM(SetInteger) SYM(GetReal) SYM(DoStep) SYM(Terminate)
    snprintf(uri, sizeof uri, "file://%s/resources", dir);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    int sep = argc;
    for (int k = first; k < argc; k++)
        if (strcmp(argv[k], "--") == 0) { sep = k; break; }
    for (int rep = 0; rep < repeat; rep++) {
        fmi2Component c = Instantiate("host", fmi2CoSimulation, "", uri, &cb, fmi2False, fmi2False);
        if (!c) {
            fprintf(stderr, "fmi2Instantiate failed\n");
            return 3;
        }
        CHECK(SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, t_end));
        for (int k = first; k < sep; k++) {
            unsigned vr;
            double x;
            if (sscanf(argv[k], "%u=i:%lf", &vr, &x) == 2) {
                fmi2Integer xi = (fmi2Integer)x;
                CHECK(SetInteger(c, &vr, 1, &xi));
            } else if (sscanf(argv[k], "%u=%lf", &vr, &x) == 2) {
                CHECK(SetReal(c, &vr, 1, &x));
            } else {
                fprintf(stderr, "bad start value %s\n", argv[k]);
                return 1;
            }
        }
        CHECK(EnterInitializationMode(c));
        CHECK(ExitInitializationMode(c));
        long n_steps = (long)(t_end / H + 0.5);
        for (long i = 0; i < n_steps; i++) {
            CHECK(DoStep(c, i * H, H, fmi2True));
            if (i == n_steps / 100)
                rss_early = peak_rss_kb();
        }
        if (rep == repeat - 1)
            for (int k = sep + 1; k < argc; k++) {
                unsigned vr = (unsigned)atoi(argv[k]);
                double v;
                CHECK(GetReal(c, &vr, 1, &v));
                printf("%u %.17g\n", vr, v);
            }
        CHECK(Terminate(c));
        FreeInstance(c);
    }
    printf("rss_kb %ld %ld\n", rss_early, peak_rss_kb());
    dlclose(lib);
    return 0;
}
