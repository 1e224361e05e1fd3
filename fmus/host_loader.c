/* railcosim FMU host loader: the binary binaries/linux64/<id>.so of a railcosim FMU, so that a host
   that is not Python (a C master, another tool's simulator) can run a pythonfmu model.

   pythonfmu's own library (shipped beside this one as <id>_pythonfmu.so) calls the Python C API but
   does not link libpython, and when it starts Python itself it finds neither the environment the FMU
   was built from nor a safe way to stop (it calls Py_Finalize from a static destructor at unload).
   This loader, at the first fmi2Instantiate:

   1. if the Python C API is already in the process and initialised (a Python host such as fmpy,
      libpython dynamically or statically linked), does nothing but forward: the host's interpreter
      runs the model, as without the loader;
   2. otherwise loads libpython with RTLD_GLOBAL and initialises it with an isolated PyConfig whose
      executable is the python of the environment the FMU was built from (RAILCOSIM_PYTHON, compiled
      in, with its libpython RAILCOSIM_LIBPYTHON), or the one named by the environment variable
      RAILCOSIM_FMU_PYTHON (with the libpython that python reports: the loader runs it once to ask),
      so that this environment's site-packages are found. Isolated: PYTHON* environment variables and the user site
      are ignored, and no signal handler is installed (the host owns its signals). BLAS is limited to
      one thread (OPENBLAS_NUM_THREADS/OMP_NUM_THREADS set to 1 unless the host set them), as in
      railcosim's own master. It then releases
      the GIL, so that pythonfmu's PyGILState_Ensure works from any host thread, and never finalises
      Python (the process ends with it);
   3. loads <id>_pythonfmu.so and forwards every fmi2 function to it. When the host unloads this
      library, or the process exits, it calls that library's finalizePythonInterpreter first. (The
      library cannot be unloaded: its C++ "unique" symbols pin it. At exit the C++ destructor of its
      static std::shared_ptr<PyState> then runs before its ELF destructor finalizePythonInterpreter,
      which assigns to the destroyed shared_ptr and frees the PyState a second time: heap corruption,
      seen as "free(): corrupted unsorted chunks" at exit. Called earlier, it empties the shared_ptr,
      and both later destructors do nothing.)

   Every Python C API function is called through a pointer found by dlsym, so this library has no
   undefined Python symbol and a host may dlopen it with RTLD_NOW. A failure is reported through the
   host's logger at fmi2Instantiate (status fmi2Fatal, category "railcosim-loader"), which then
   returns NULL.

   Compile-time definitions (fmus/host_loader.py): RAILCOSIM_PYTHON, RAILCOSIM_LIBPYTHON (C string
   literals: the python executable and the libpython path of the build environment). Python.h
   supplies the PyConfig layout and PY_MAJOR_VERSION/PY_MINOR_VERSION of that interpreter; a libpython
   of another minor version is refused. */
#define _GNU_SOURCE
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <dlfcn.h>
#include <errno.h>
#include <limits.h>
#include <pthread.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

extern char **environ;

#include "fmi2Functions.h"

#define PYTHON_VARIABLE "RAILCOSIM_FMU_PYTHON"
#define LOG_CATEGORY "railcosim-loader"
#define REAL_SUFFIX "_pythonfmu.so"
#define STR_(x) #x
#define STR(x) STR_(x)
#define PY_MINOR_PREFIX STR(PY_MAJOR_VERSION) "." STR(PY_MINOR_VERSION) "."

/* The fmi2 functions forwarded to pythonfmu's library (all but the two that need no instance). */
#define FORWARDED(X)                                                                                   \
    X(SetDebugLogging) X(Instantiate) X(FreeInstance) X(SetupExperiment) X(EnterInitializationMode)    \
    X(ExitInitializationMode) X(Terminate) X(Reset) X(GetReal) X(GetInteger) X(GetBoolean) X(GetString) \
    X(SetReal) X(SetInteger) X(SetBoolean) X(SetString) X(GetFMUstate) X(SetFMUstate) X(FreeFMUstate)  \
    X(SerializedFMUstateSize) X(SerializeFMUstate) X(DeSerializeFMUstate) X(GetDirectionalDerivative)  \
    X(SetRealInputDerivatives) X(GetRealOutputDerivatives) X(DoStep) X(CancelStep) X(GetStatus)        \
    X(GetRealStatus) X(GetIntegerStatus) X(GetBooleanStatus) X(GetStringStatus)

static struct {
#define MEMBER(name) fmi2##name##TYPE *name;
    FORWARDED(MEMBER)
#undef MEMBER
} real;

static pthread_mutex_t load_lock = PTHREAD_MUTEX_INITIALIZER;
static void (*release_pythonfmu)(void); /* pythonfmu's finalizePythonInterpreter, if it has one */
static int loaded; /* 1: `real` is complete (set once, before any instance exists, so read without the lock) */
static char failure[3 * PATH_MAX]; /* why loading failed ("" if it has not); loading is tried once */

static int fail(const char *format, ...) {
    va_list args;
    va_start(args, format);
    vsnprintf(failure, sizeof failure, format, args);
    va_end(args);
    return -1;
}

/* The libpython of the python `exe`, as that python reports it (sysconfig's LIBDIR/INSTSONAME). */
static int libpython_of(const char *exe, char *out, size_t size) {
    static const char script[] = "import os, sysconfig as s; v = s.get_config_var; "
                                 "print(os.path.join(v('LIBDIR'), v('INSTSONAME')) if v('Py_ENABLE_SHARED') else '')";
    char *argv[] = {(char *)exe, "-I", "-c", (char *)script, NULL};
    int fds[2];
    if (pipe(fds) != 0) return fail("cannot ask %s for its libpython: %s", exe, strerror(errno));
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, fds[1], STDOUT_FILENO);
    posix_spawn_file_actions_addclose(&actions, fds[0]);
    pid_t pid;
    int err = posix_spawn(&pid, exe, &actions, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&actions);
    close(fds[1]);
    size_t len = 0;
    ssize_t got;
    while (err == 0 && (got = read(fds[0], out + len, size - 1 - len)) > 0 && len + (size_t)got < size - 1) len += got;
    close(fds[0]);
    if (err != 0) return fail(PYTHON_VARIABLE "=%s: cannot run it: %s", exe, strerror(err));
    int status = 0;
    int waited = waitpid(pid, &status, 0) == pid; /* not if the host ignores SIGCHLD: then trust the output */
    out[len] = '\0';
    out[strcspn(out, "\n")] = '\0';
    if ((waited && !(WIFEXITED(status) && WEXITSTATUS(status) == 0)) || (!waited && len == 0))
        return fail(PYTHON_VARIABLE "=%s: it did not say where its libpython is (is it a CPython?)", exe);
    if (out[0] == '\0')
        return fail(PYTHON_VARIABLE "=%s has no shared libpython (a Python built without --enable-shared)", exe);
    return 0;
}

#define PY_API(X)                                                                                      \
    X(Py_IsInitialized) X(Py_GetVersion) X(PyConfig_InitIsolatedConfig) X(PyConfig_SetBytesString)      \
    X(Py_InitializeFromConfig) X(PyConfig_Clear) X(PyStatus_Exception) X(PyEval_SaveThread)

/* Start Python in this process unless it runs already (see the file comment). */
static int start_python(void) {
    int (*running)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    if (running != NULL && running()) return 0;

    const char *chosen = getenv(PYTHON_VARIABLE);
    int overridden = chosen != NULL && chosen[0] != '\0';
    const char *exe = overridden ? chosen : RAILCOSIM_PYTHON;
    if (access(exe, X_OK) != 0)
        return overridden ? fail(PYTHON_VARIABLE "=%s: no such executable (expected the python of an environment "
                                 "with the packages this FMU needs)", exe)
                          : fail("%s, the python of the environment this FMU was built from, is gone: set "
                                 PYTHON_VARIABLE " to the python of an environment with the packages it needs", exe);
    char libpython[PATH_MAX];
    if (!overridden)
        snprintf(libpython, sizeof libpython, "%s", RAILCOSIM_LIBPYTHON);
    else if (libpython_of(exe, libpython, sizeof libpython) != 0)
        return -1;

    /* the host's libpython if it has one (not initialised), else ours: local until its version is checked */
    void *py = RTLD_DEFAULT;
    if (running == NULL && (py = dlopen(libpython, RTLD_NOW | RTLD_LOCAL)) == NULL)
        return fail("cannot load libpython for %s: %s", exe, dlerror());
    struct {
#define MEMBER(name) __typeof__(&name) name;
        PY_API(MEMBER)
#undef MEMBER
    } api;
#define FIND(name) \
    if ((api.name = (__typeof__(&name))dlsym(py, #name)) == NULL) return fail("%s has no %s", libpython, #name);
    PY_API(FIND)
#undef FIND
    const char *version = api.Py_GetVersion();
    if (strncmp(version, PY_MINOR_PREFIX, strlen(PY_MINOR_PREFIX)) != 0) {
        fail("%s is Python %.*s; this FMU was built for Python " STR(PY_MAJOR_VERSION) "." STR(PY_MINOR_VERSION),
             running ? "the host's libpython" : libpython, (int)strcspn(version, " "), version);
        if (py != RTLD_DEFAULT) dlclose(py); /* after formatting: `version` lives in it */
        return -1;
    }
    /* pythonfmu's library finds the C API in the global scope */
    if (py != RTLD_DEFAULT && dlopen(libpython, RTLD_NOW | RTLD_NOLOAD | RTLD_GLOBAL) == NULL)
        return fail("cannot make %s global: %s", libpython, dlerror());
    if (api.Py_IsInitialized()) return 0;

    /* The models use small matrices: BLAS worker threads only add contention (and differ in the last bits
       from a one-thread run). Only when this loader starts Python, and only where the host set nothing. */
    setenv("OPENBLAS_NUM_THREADS", "1", 0);
    setenv("OMP_NUM_THREADS", "1", 0);
    PyConfig config;
    api.PyConfig_InitIsolatedConfig(&config); /* also: install_signal_handlers = 0 */
    PyStatus status = api.PyConfig_SetBytesString(&config, &config.executable, exe);
    if (!api.PyStatus_Exception(status)) status = api.Py_InitializeFromConfig(&config);
    api.PyConfig_Clear(&config);
    if (api.PyStatus_Exception(status))
        return fail("starting Python %s from %s failed: %s%s%s", version, exe, status.func ? status.func : "",
                    status.func ? ": " : "", status.err_msg ? status.err_msg : "(no message)");
    api.PyEval_SaveThread();
    return 0;
}

/* Release pythonfmu's interpreter guard in time (see the file comment); the host has freed its
   instances by now (FMI). It never finalises Python: the guard knows Python was running before it. */
static void release_pythonfmu_guard(void) {
    if (release_pythonfmu != NULL) release_pythonfmu();
}

/* Load pythonfmu's library <this library without .so>_pythonfmu.so and find every forwarded function. */
static int load_real(void) {
    Dl_info self;
    char path[PATH_MAX];
    if (dladdr((void *)&start_python, &self) == 0 || self.dli_fname == NULL) return fail("cannot find this library's path");
    size_t n = strlen(self.dli_fname);
    if (n < 3 || strcmp(self.dli_fname + n - 3, ".so") != 0 || n - 3 + sizeof REAL_SUFFIX > sizeof path)
        return fail("unexpected library path %s", self.dli_fname);
    snprintf(path, sizeof path, "%.*s%s", (int)(n - 3), self.dli_fname, REAL_SUFFIX);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) return fail("cannot load %s: %s", path, dlerror());
    /* Registered after that library registered its static destructors, so it runs before them at exit;
       registered from this library, it also runs when the host dlcloses this library. */
    release_pythonfmu = (void (*)(void))dlsym(lib, "finalizePythonInterpreter");
    atexit(release_pythonfmu_guard);
#define FIND(name) \
    if ((real.name = (fmi2##name##TYPE *)dlsym(lib, "fmi2" #name)) == NULL) return fail("%s has no fmi2%s", path, #name);
    FORWARDED(FIND)
#undef FIND
    return 0;
}

static int load(void) {
    pthread_mutex_lock(&load_lock);
    if (!loaded && failure[0] == '\0' && start_python() == 0 && load_real() == 0) loaded = 1;
    int ok = loaded;
    pthread_mutex_unlock(&load_lock);
    return ok;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    if (!load()) {
        if (functions != NULL && functions->logger != NULL)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Fatal, LOG_CATEGORY, "%s", failure);
        else
            fprintf(stderr, LOG_CATEGORY ": %s\n", failure);
        return NULL;
    }
    return real.Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions, visible, loggingOn);
}

/* Every other function takes an instance, which exists only once `real` is complete. */
#define FORWARD(name, ...) return loaded ? real.name(__VA_ARGS__) : fmi2Error

void fmi2FreeInstance(fmi2Component c) {
    if (loaded) real.FreeInstance(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[]) {
    FORWARD(SetDebugLogging, c, loggingOn, nCategories, categories);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    FORWARD(SetupExperiment, c, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { FORWARD(EnterInitializationMode, c); }

fmi2Status fmi2ExitInitializationMode(fmi2Component c) { FORWARD(ExitInitializationMode, c); }

fmi2Status fmi2Terminate(fmi2Component c) { FORWARD(Terminate, c); }

fmi2Status fmi2Reset(fmi2Component c) { FORWARD(Reset, c); }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    FORWARD(GetReal, c, vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    FORWARD(GetInteger, c, vr, nvr, value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    FORWARD(GetBoolean, c, vr, nvr, value);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    FORWARD(GetString, c, vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    FORWARD(SetReal, c, vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    FORWARD(SetInteger, c, vr, nvr, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    FORWARD(SetBoolean, c, vr, nvr, value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    FORWARD(SetString, c, vr, nvr, value);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) { FORWARD(GetFMUstate, c, state); }

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) { FORWARD(SetFMUstate, c, state); }

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) { FORWARD(FreeFMUstate, c, state); }

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    FORWARD(SerializedFMUstateSize, c, state, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    FORWARD(SerializeFMUstate, c, state, bytes, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    FORWARD(DeSerializeFMUstate, c, bytes, size, state);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference unknown[], size_t nUnknown,
                                        const fmi2ValueReference known[], size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    FORWARD(GetDirectionalDerivative, c, unknown, nUnknown, known, nKnown, dvKnown, dvUnknown);
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    FORWARD(SetRealInputDerivatives, c, vr, nvr, order, value);
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    FORWARD(GetRealOutputDerivatives, c, vr, nvr, order, value);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
    FORWARD(DoStep, c, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentCommunicationPoint);
}

fmi2Status fmi2CancelStep(fmi2Component c) { FORWARD(CancelStep, c); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) { FORWARD(GetStatus, c, s, value); }

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    FORWARD(GetRealStatus, c, s, value);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    FORWARD(GetIntegerStatus, c, s, value);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    FORWARD(GetBooleanStatus, c, s, value);
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    FORWARD(GetStringStatus, c, s, value);
}
