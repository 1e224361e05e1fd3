/* A minimal FMI 2.0 co-simulation master in C, standing in for a non-Python host.

   usage: c_host UNZIP_DIR MODEL_IDENTIFIER GUID N_STEPS STEP_SIZE [VR=VALUE...] VR...

   dlopens UNZIP_DIR/binaries/linux64/MODEL_IDENTIFIER.so (RTLD_NOW: every symbol must resolve at
   load), instantiates it with the resources URI (debug logging on, so errors reach stderr), runs
   setupExperiment(0), enters initialization mode, sets the Real inputs given as VR=VALUE (held for
   the whole run), exits initialization mode, does N_STEPS doSteps of STEP_SIZE on a second thread
   (FMI lets a host call an instance from any thread, one call at a time), terminates, frees and
   dlcloses it. It prints one line per communication point: the time and the Real value of
   every output VR (%.17g, space separated). Exit 0 only if every call returned fmi2OK and every
   value is finite; 1 otherwise, with the reason on stderr. */
#include <dlfcn.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env;
    va_list args;
    va_start(args, message);
    fprintf(stderr, "[%s] %s status=%d: ", instance ? instance : "?", category ? category : "", (int)status);
    vfprintf(stderr, message, args);
    fputc('\n', stderr);
    va_end(args);
}

static void *symbol(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (f == NULL) {
        fprintf(stderr, "c_host: missing %s: %s\n", name, dlerror());
        exit(1);
    }
    return f;
}

#define CHECK(call)                                                     \
    do {                                                                \
        fmi2Status status_ = (call);                                    \
        if (status_ != fmi2OK) {                                        \
            fprintf(stderr, "c_host: %s returned %d\n", #call, status_); \
            return 1;                                                   \
        }                                                               \
    } while (0)

static int print_outputs(fmi2GetRealTYPE *get_real, fmi2Component c, double t, const fmi2ValueReference *vr,
                         size_t n, fmi2Real *values) {
    CHECK(get_real(c, vr, n, values));
    printf("%.17g", t);
    for (size_t i = 0; i < n; i++) {
        if (!isfinite(values[i])) {
            fprintf(stderr, "c_host: value reference %u is %g at t=%g\n", vr[i], values[i], t);
            return 1;
        }
        printf(" %.17g", values[i]);
    }
    putchar('\n');
    return 0;
}

struct stepping {
    fmi2DoStepTYPE *do_step;
    fmi2GetRealTYPE *get_real;
    fmi2Component c;
    int n_steps;
    double h;
    const fmi2ValueReference *vr;
    size_t n;
    fmi2Real *values;
    int failed;
};

static void *step_all(void *arg) {
    struct stepping *s = arg;
    for (int k = 0; k < s->n_steps && !s->failed; k++) {
        fmi2Status status = s->do_step(s->c, k * s->h, s->h, fmi2True);
        if (status != fmi2OK) {
            fprintf(stderr, "c_host: fmi2DoStep at step %d returned %d\n", k, status);
            s->failed = 1;
        } else {
            s->failed = print_outputs(s->get_real, s->c, (k + 1) * s->h, s->vr, s->n, s->values);
        }
    }
    return NULL;
}

int main(int argc, char **argv) {
    if (argc < 7) {
        fprintf(stderr, "usage: %s UNZIP_DIR MODEL_IDENTIFIER GUID N_STEPS STEP_SIZE [VR=VALUE...] VR...\n", argv[0]);
        return 1;
    }
    setvbuf(stdout, NULL, _IOLBF, 0); /* a crash then shows how far the run got */
    const char *dir = argv[1], *id = argv[2], *guid = argv[3];
    int n_steps = atoi(argv[4]);
    double h = atof(argv[5]);
    size_t n = 0, n_in = 0, slots = (size_t)(argc - 6);
    fmi2ValueReference *vr = malloc(slots * sizeof *vr), *vr_in = malloc(slots * sizeof *vr_in);
    fmi2Real *values = malloc(slots * sizeof *values), *inputs = malloc(slots * sizeof *inputs);
    for (int a = 6; a < argc; a++) {
        char *end;
        unsigned long ref = strtoul(argv[a], &end, 10);
        if (*end == '=') {
            vr_in[n_in] = (fmi2ValueReference)ref;
            inputs[n_in++] = strtod(end + 1, NULL);
        } else {
            vr[n++] = (fmi2ValueReference)ref;
        }
    }

    char path[4096], uri[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, id);
    snprintf(uri, sizeof uri, "file://%s/resources", dir);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "c_host: dlopen %s: %s\n", path, dlerror());
        return 1;
    }
    fmi2InstantiateTYPE *instantiate = symbol(lib, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = symbol(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter = symbol(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *exit_init = symbol(lib, "fmi2ExitInitializationMode");
    fmi2GetRealTYPE *get_real = symbol(lib, "fmi2GetReal");
    fmi2SetRealTYPE *set_real = symbol(lib, "fmi2SetReal");
    fmi2DoStepTYPE *do_step = symbol(lib, "fmi2DoStep");
    fmi2TerminateTYPE *terminate = symbol(lib, "fmi2Terminate");
    fmi2FreeInstanceTYPE *free_instance = symbol(lib, "fmi2FreeInstance");
    fmi2GetVersionTYPE *get_version = symbol(lib, "fmi2GetVersion");
    if (strcmp(get_version(), "2.0") != 0) {
        fprintf(stderr, "c_host: fmi2GetVersion() = %s\n", get_version());
        return 1;
    }

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("c_host", fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2True);
    if (c == NULL) {
        fprintf(stderr, "c_host: fmi2Instantiate returned NULL\n");
        return 1;
    }
    CHECK(setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(enter(c));
    if (n_in > 0) CHECK(set_real(c, vr_in, n_in, inputs));
    CHECK(exit_init(c));
    if (print_outputs(get_real, c, 0.0, vr, n, values)) return 1;
    struct stepping stepping = {do_step, get_real, c, n_steps, h, vr, n, values, 0};
    pthread_t stepper;
    pthread_attr_t attr; /* the stack of a main thread (8 MiB), whatever the default for threads is */
    if (pthread_attr_init(&attr) != 0 || pthread_attr_setstacksize(&attr, 8u << 20) != 0 ||
        pthread_create(&stepper, &attr, step_all, &stepping) != 0 || pthread_join(stepper, NULL) != 0) {
        fprintf(stderr, "c_host: cannot run the stepping thread\n");
        return 1;
    }
    if (stepping.failed) return 1;
    CHECK(terminate(c));
    free_instance(c);
    if (dlclose(lib) != 0) {
        fprintf(stderr, "c_host: dlclose: %s\n", dlerror());
        return 1;
    }
    free(vr);
    free(vr_in);
    free(values);
    free(inputs);
    fflush(stdout);
    return 0;
}
