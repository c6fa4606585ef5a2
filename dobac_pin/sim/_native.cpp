// The fused tick's loop in compiled code: dobac_pin.sim._native.
//
// A run on a plant integrated stage by stage (dobac_pin.sim.tick.fused_parts) makes, per
// tick, one pin.crba on the controller's nominal model (and its nonLinearEffects for a
// controller that needs them), the controller's compiled kernel with RK4's stage 0, then
// four pin.aba on the true model with RK4's stages between them, then the log row and the
// divergence check. Driven from Python, each of those ten calls pays the interpreter's and
// the bindings' charge; here the loop runs in C++: Pinocchio's algorithms are called
// directly (the same compiled algorithms the `pin` wheel's bindings call, so the same
// numbers, bit for bit), and the compiled parts of the tick (numba functions) through C
// function pointers (numba cfuncs, dobac_pin.sim.native), with raw pointers into the very
// arrays the Python tick uses. Nothing here computes what those parts compute: this file
// only sequences them.
//
// Built at install against the pin wheel's headers and libraries (setup.py); loaded after
// `import pinocchio`, whose libraries it links.

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <boost/python.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

#include <cstdint>
#include <string>

namespace bp = boost::python;
using pinocchio::Data;
using pinocchio::Model;
using Vector = Eigen::VectorXd;
using VectorMap = Eigen::Map<const Vector>;
using VectorRef = Eigen::Ref<const Vector>;

// The compiled parts' C signatures (dobac_pin.sim.native: START, SENSE, STAGE, END).
// Each returns a status: 0 done, 1 the part raised (a mass matrix not positive definite);
// END returns the divergence check: -1 go on, >= 0 stop, -2 it raised.
typedef int64_t (*start_fn)(int64_t k, double t, double* P, int64_t nP, double* X,
                            int64_t nX, double* REF, int64_t n_ref, double* M, double* B,
                            double* E, int64_t nv, double* SP, int64_t nSP, double* SX,
                            int64_t nSX);
typedef int64_t (*sense_fn)(int64_t k, double* SP, int64_t nSP, double* SX, int64_t nSX,
                            double* q, double* v, int64_t nv);
typedef int64_t (*stage_fn)(int64_t i, double h, double t, double* B, double* a, double* E,
                            int64_t nv);
typedef int64_t (*kernel_fn)(double* P, int64_t nP, double* X, int64_t nX, const double* q,
                             const double* v, const double* s, const double* s_dot,
                             const double* s_ddot, double* M, int64_t nv);
typedef int64_t (*end_fn)(int64_t k, double h, double* B, double* a, double* a1, double* M,
                          double* LOG, int64_t log_rows, int64_t log_width, double* X,
                          int64_t n_out, double* W, double max_velocity, int64_t every,
                          int64_t nv);

namespace {

constexpr int64_t RAISED = -2;  // what run() returns when a compiled part raised

struct Array {  // a C-contiguous float64 array the loop writes into or reads from
  PyObject* owner = nullptr;
  double* data = nullptr;
  Py_ssize_t size = 0;
};

struct Loop {
  PyObject* refs[5] = {};  // the models and datas, kept alive with the loop
  const Model* model = nullptr;  // the controller's nominal model
  Data* data = nullptr;
  Data* truth = nullptr;  // the nominal model at the true q (sensed runs), or null
  const Model* plant_model = nullptr;
  Data* plant_data = nullptr;
  Array P, X, REF, M, B, E, LOG, W, FF, SP, SX;
  int64_t nv = 0, n_ref = 0, log_rows = 0, log_width = 0, n_out = 0, every = 1;
  int64_t terms_at = -1;  // where nonLinearEffects go in X, or -1: none
  int64_t ff_at = -1;     // where the tick's feed-forward row goes in X, or -1: none
  int64_t sx_q = 0, sx_v = 0;  // the rows of SX the sensors leave q_m and v_m in
  double h = 0.0, max_velocity = 0.0;
  start_fn start = nullptr;
  sense_fn sense = nullptr;
  stage_fn stage = nullptr;
  end_fn end = nullptr;
  Vector a1, a, M_truth;  // the tick's first and last accelerations, the truth's M
};

void release(Array& array) {
  Py_CLEAR(array.owner);
  array.data = nullptr;
}

void destroy(PyObject* capsule) {
  auto* loop = static_cast<Loop*>(PyCapsule_GetPointer(capsule, "dobac_pin.native.Loop"));
  if (loop == nullptr) return;
  for (auto& ref : loop->refs) Py_CLEAR(ref);
  for (Array* array : {&loop->P, &loop->X, &loop->REF, &loop->M, &loop->B, &loop->E,
                       &loop->LOG, &loop->W, &loop->FF, &loop->SP, &loop->SX})
    release(*array);
  delete loop;
}

// A C-contiguous float64 buffer of at least `size` entries, writable unless `read_only`
// (None: none, allowed when `optional`), or a Python exception.
bool take(PyObject* obj, Py_ssize_t size, Array& out, bool optional = false,
          bool read_only = false) {
  if (obj == Py_None && optional) return true;
  Py_buffer view;
  const int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (read_only ? 0 : PyBUF_WRITABLE);
  if (PyObject_GetBuffer(obj, &view, flags) < 0) return false;
  bool ok = view.itemsize == 8 && view.format != nullptr && view.format[0] == 'd' &&
            view.format[1] == '\0' && view.len / 8 >= size;
  if (ok) {
    out.owner = obj;
    Py_INCREF(obj);
    out.data = static_cast<double*>(view.buf);
    out.size = view.len / 8;
  }
  PyBuffer_Release(&view);
  if (!ok) PyErr_SetString(PyExc_TypeError, "expected a C-contiguous float64 array, large enough");
  return ok;
}

template <typename T>
T* extract(PyObject* obj, const char* what) {
  bp::extract<T&> got{bp::object(bp::handle<>(bp::borrowed(obj)))};
  if (!got.check()) {
    PyErr_Format(PyExc_TypeError, "expected a pinocchio %s", what);
    return nullptr;
  }
  return &got();
}

// The nominal mass matrix at q into M, row-major, as pin.crba returns it: crba fills the
// upper triangle (what the kernels read), the bindings copy it into the lower one (in
// data.M too).
void mass_matrix(const Model& model, Data& data, const double* q, double* M) {
  pinocchio::crba(model, data, VectorRef(VectorMap(q, model.nq)), pinocchio::Convention::LOCAL);
  data.M.triangularView<Eigen::StrictlyLower>() = data.M.transpose();
  const int64_t nv = model.nv;
  for (int64_t i = 0; i < nv; ++i)
    for (int64_t j = 0; j < nv; ++j) M[i * nv + j] = data.M(i, j);
}

// One pin.aba on the true model at stage state (q, v) = rows 2, 3 of B under row 7,
// into a.
void acceleration(Loop& L, Vector& a) {
  const int64_t nv = L.nv;
  const double* B = L.B.data;
  pinocchio::aba(*L.plant_model, *L.plant_data, VectorRef(VectorMap(B + 2 * nv, nv)),
                 VectorRef(VectorMap(B + 3 * nv, nv)), VectorRef(VectorMap(B + 7 * nv, nv)),
                 pinocchio::Convention::LOCAL);
  a = L.plant_data->ddq;
}

// What the controller reads at tick k besides the state (q, v): the nominal mass matrix
// into M, the model terms h(q, v) = C v + G into X, the feed-forward row into X.
void controller_inputs(Loop& L, int64_t k, const double* q, const double* v) {
  const int64_t nv = L.nv;
  double* X = L.X.data;
  mass_matrix(*L.model, *L.data, q, L.M.data);
  if (L.terms_at >= 0) {
    pinocchio::nonLinearEffects(*L.model, *L.data, VectorRef(VectorMap(q, L.model->nq)),
                                VectorRef(VectorMap(v, nv)));
    for (int64_t j = 0; j < nv; ++j) X[L.terms_at + j] = L.data->nle[j];
  }
  if (L.ff_at >= 0)
    for (int64_t j = 0; j < nv; ++j) X[L.ff_at + j] = L.FF.data[k * nv + j];
}

// Tick k at time t: what dobac_pin.sim.tick's fused parts do, in their order.
int64_t tick(Loop& L, int64_t k, double t) {
  const int64_t nv = L.nv;
  double* B = L.B.data;
  double* X = L.X.data;
  double* q = B;  // the true state, rows 0 and 1 of B
  double* v = B + nv;
  if (L.sense != nullptr) {  // the sensors, then the controller reads what they left
    if (L.sense(k, L.SP.data, L.SP.size, L.SX.data, L.SX.size, q, v, nv) != 0) return RAISED;
    q = L.SX.data + L.sx_q * nv;
    v = L.SX.data + L.sx_v * nv;
  }
  controller_inputs(L, k, q, v);
  if (L.start(k, t, L.P.data, L.P.size, X, L.X.size, L.REF.data, L.n_ref, L.M.data, B,
              L.E.data, nv, L.SP.data, L.SP.size, L.SX.data, L.SX.size) != 0)
    return RAISED;
  acceleration(L, L.a1);
  L.stage(1, L.h, t, B, L.a1.data(), L.E.data, nv);
  acceleration(L, L.a);
  L.stage(2, L.h, t, B, L.a.data(), L.E.data, nv);
  acceleration(L, L.a);
  L.stage(3, L.h, t, B, L.a.data(), L.E.data, nv);
  acceleration(L, L.a);
  double* M_log = L.M.data;
  if (L.truth != nullptr && k % L.every == 0) {  // the nominal M at the true q, for the log
    mass_matrix(*L.model, *L.truth, B, L.M_truth.data());
    M_log = L.M_truth.data();
  }
  return L.end(k, L.h, B, L.a.data(), L.a1.data(), M_log, L.LOG.data, L.log_rows,
               L.log_width, X, L.n_out, L.W.data, L.max_velocity, L.every, nv);
}

PyObject* make_loop(PyObject*, PyObject* args) {
  PyObject *model, *data, *truth, *plant_model, *plant_data;
  PyObject *P, *X, *REF, *M, *B, *E, *LOG, *W, *FF, *SP, *SX;
  long long nv, n_ref, log_rows, log_width, n_out, every, terms_at, ff_at, sx_q, sx_v, e_rows;
  double h, max_velocity;
  unsigned long long start, sense, stage, end;
  if (!PyArg_ParseTuple(args, "OOOOOOOOOOOOOOOOLLLLLLLLLLLddKKKK", &model, &data,
                        &truth, &plant_model, &plant_data, &P, &X, &REF, &M, &B, &E, &LOG,
                        &W, &FF, &SP, &SX, &nv, &n_ref, &log_rows, &log_width, &n_out,
                        &every, &terms_at, &ff_at, &sx_q, &sx_v, &e_rows, &h, &max_velocity,
                        &start, &sense, &stage, &end))
    return nullptr;
  auto* L = new Loop();
  PyObject* capsule = PyCapsule_New(L, "dobac_pin.native.Loop", destroy);
  if (capsule == nullptr) {
    delete L;
    return nullptr;
  }
  L->model = extract<Model>(model, "Model");
  L->data = L->model ? extract<Data>(data, "Data") : nullptr;
  L->truth = (L->data && truth != Py_None) ? extract<Data>(truth, "Data") : nullptr;
  L->plant_model = L->data ? extract<Model>(plant_model, "Model") : nullptr;
  L->plant_data = L->plant_model ? extract<Data>(plant_data, "Data") : nullptr;
  if (L->plant_data == nullptr || (truth != Py_None && L->truth == nullptr)) {
    Py_DECREF(capsule);
    return nullptr;
  }
  PyObject* objs[5] = {model, data, truth, plant_model, plant_data};
  for (int i = 0; i < 5; ++i) {
    L->refs[i] = objs[i];
    Py_INCREF(objs[i]);
  }
  L->nv = nv;
  const Py_ssize_t n = nv;
  bool sensed = sense != 0;
  if (nv < 1 || n_ref < 0 || every < 1 || e_rows < 1 || n_out < 0 || log_rows < 0) {
    PyErr_SetString(PyExc_ValueError, "sizes out of range");
    Py_DECREF(capsule);
    return nullptr;
  }
  // What the loop reads and writes: a log row is q, v, tau, out and f + d (nq = nv here);
  // the sensors' rows of SX hold q_m and v_m.
  const long long row = 4 * nv + n_out, recorded = (n_ref + every - 1) / every;
  const long long sx_rows = 1 + (sx_q > sx_v ? sx_q : sx_v);
  if (!take(P, 1, L->P) || !take(X, n_out, L->X) || !take(REF, n_ref * 3 * n, L->REF) ||
      !take(M, n * n, L->M) || !take(B, 8 * n, L->B) || !take(E, e_rows * n, L->E) ||
      !take(LOG, log_rows * log_width, L->LOG) || !take(W, (n + 1) * n, L->W) ||
      !take(FF, n_ref * n, L->FF, ff_at < 0, true) || !take(SP, 1, L->SP, !sensed) ||
      !take(SX, sx_rows * n, L->SX, !sensed)) {
    Py_DECREF(capsule);
    return nullptr;
  }
  if ((n_ref > 0 && (log_width < row || log_rows < recorded)) ||
      (terms_at >= 0 && terms_at + nv > L->X.size) || (ff_at >= 0 && ff_at + nv > L->X.size) ||
      sx_q < 0 || sx_v < 0) {
    PyErr_SetString(PyExc_ValueError, "the log, or a field of X or SX, is out of bounds");
    Py_DECREF(capsule);
    return nullptr;
  }
  if (L->model->nv != nv || L->plant_model->nv != nv || L->model->nq != nv ||
      L->plant_model->nq != nv) {
    PyErr_SetString(PyExc_ValueError, "the models must have nq = nv = the arrays' nv");
    Py_DECREF(capsule);
    return nullptr;
  }
  L->n_ref = n_ref;
  L->log_rows = log_rows;
  L->log_width = log_width;
  L->n_out = n_out;
  L->every = every;
  L->terms_at = terms_at;
  L->ff_at = ff_at;
  L->sx_q = sx_q;
  L->sx_v = sx_v;
  L->h = h;
  L->max_velocity = max_velocity;
  L->start = reinterpret_cast<start_fn>(static_cast<uintptr_t>(start));
  L->sense = sensed ? reinterpret_cast<sense_fn>(static_cast<uintptr_t>(sense)) : nullptr;
  L->stage = reinterpret_cast<stage_fn>(static_cast<uintptr_t>(stage));
  L->end = reinterpret_cast<end_fn>(static_cast<uintptr_t>(end));
  L->a1.resize(nv);
  L->a.resize(nv);
  L->M_truth.resize(nv * nv);
  return capsule;
}

// run(loop, k0, k1, first, dt): ticks k0 .. k1 - 1 at t = (first + k) dt; returns -1, the
// tick that stopped the run, or -2 - k where tick k's compiled part raised.
PyObject* run(PyObject*, PyObject* const* args, Py_ssize_t nargs) {
  if (nargs != 5) {
    PyErr_SetString(PyExc_TypeError, "run(loop, k0, k1, first, dt)");
    return nullptr;
  }
  auto* L = static_cast<Loop*>(PyCapsule_GetPointer(args[0], "dobac_pin.native.Loop"));
  if (L == nullptr) return nullptr;
  const long long k0 = PyLong_AsLongLong(args[1]), k1 = PyLong_AsLongLong(args[2]);
  const long long first = PyLong_AsLongLong(args[3]);
  const double dt = PyFloat_AsDouble(args[4]);
  if (PyErr_Occurred()) return nullptr;
  if (k0 < 0 || k1 > L->n_ref || k0 > k1) {
    PyErr_SetString(PyExc_ValueError, "ticks outside the run");
    return nullptr;
  }
  long long stop = -1;
  std::string failed;  // what a Pinocchio call threw, if one did
  Py_BEGIN_ALLOW_THREADS
  try {
    for (long long k = k0; k < k1; ++k) {
      const int64_t bad = tick(*L, k, static_cast<double>(first + k) * dt);
      if (bad == RAISED) {
        stop = -2 - k;
        break;
      }
      if (bad >= 0) {
        stop = k;
        break;
      }
    }
  } catch (const std::exception& exc) {
    failed = exc.what();
  }
  Py_END_ALLOW_THREADS
  if (!failed.empty()) {
    PyErr_Format(PyExc_RuntimeError, "Pinocchio raised in the compiled loop: %s", failed.c_str());
    return nullptr;
  }
  return PyLong_FromLongLong(stop);
}

// The controller's step of ticks k0 .. k1 - 1 alone at recorded states, row k of Q and V
// (its mass matrix, model terms, feed-forward row and kernel, as the loop makes them), or
// one aba of the plant per row of Q, V, TAU: what benchmarks/controllers.py times.
// steps(loop, Q, V, k0, k1, kernel), kernel the address of the controller's kernel as a C
// function (dobac_pin.sim.native: KERNEL); accelerations(loop, Q, V, TAU, k0, k1); Q, V,
// TAU C-contiguous (rows, nv) float64, rows >= k1.
bool rows_of(Loop& L, PyObject* const* arrays, int count, long long k1, Array* out) {
  for (int i = 0; i < count; ++i) {
    if (!take(arrays[i], k1 * L.nv, out[i], false, true)) {
      for (int j = 0; j < i; ++j) release(out[j]);
      return false;
    }
  }
  return true;
}

// f() with a C++ exception (Pinocchio's argument checks) turned into a Python one.
template <typename F>
bool guarded(F&& f) {
  try {
    f();
    return true;
  } catch (const std::exception& exc) {
    PyErr_Format(PyExc_RuntimeError, "Pinocchio raised in the compiled loop: %s", exc.what());
    return false;
  }
}

PyObject* steps(PyObject*, PyObject* const* args, Py_ssize_t nargs) {
  if (nargs != 6) {
    PyErr_SetString(PyExc_TypeError, "steps(loop, Q, V, k0, k1, kernel)");
    return nullptr;
  }
  auto* L = static_cast<Loop*>(PyCapsule_GetPointer(args[0], "dobac_pin.native.Loop"));
  if (L == nullptr) return nullptr;
  const long long k0 = PyLong_AsLongLong(args[3]), k1 = PyLong_AsLongLong(args[4]);
  const auto address = static_cast<uintptr_t>(PyLong_AsUnsignedLongLong(args[5]));
  if (PyErr_Occurred()) return nullptr;
  if (k0 < 0 || k1 > L->n_ref || k0 > k1 || address == 0) {
    PyErr_SetString(PyExc_ValueError, "ticks outside the run, or no kernel");
    return nullptr;
  }
  const auto kernel = reinterpret_cast<kernel_fn>(address);
  Array QV[2];
  if (!rows_of(*L, args + 1, 2, k1, QV)) return nullptr;
  const int64_t nv = L->nv;
  double* X = L->X.data;
  long long raised = -1;
  const bool ok = guarded([&] {
    for (long long k = k0; k < k1 && raised < 0; ++k) {
      const double* q = QV[0].data + k * nv;
      const double* v = QV[1].data + k * nv;
      const double* ref = L->REF.data + k * 3 * nv;  // s, s', s'' of tick k
      controller_inputs(*L, k, q, v);
      if (kernel(L->P.data, L->P.size, X, L->X.size, q, v, ref, ref + nv, ref + 2 * nv,
                 L->M.data, nv) != 0)
        raised = k;
    }
  });
  release(QV[0]);
  release(QV[1]);
  return ok ? PyLong_FromLongLong(raised) : nullptr;
}

PyObject* accelerations(PyObject*, PyObject* const* args, Py_ssize_t nargs) {
  if (nargs != 6) {
    PyErr_SetString(PyExc_TypeError, "accelerations(loop, Q, V, TAU, k0, k1)");
    return nullptr;
  }
  auto* L = static_cast<Loop*>(PyCapsule_GetPointer(args[0], "dobac_pin.native.Loop"));
  if (L == nullptr) return nullptr;
  const long long k0 = PyLong_AsLongLong(args[4]), k1 = PyLong_AsLongLong(args[5]);
  if (PyErr_Occurred()) return nullptr;
  if (k0 < 0 || k0 > k1) {
    PyErr_SetString(PyExc_ValueError, "rows outside the tables");
    return nullptr;
  }
  Array QVT[3];
  if (!rows_of(*L, args + 1, 3, k1, QVT)) return nullptr;
  const int64_t nv = L->nv;
  const bool ok = guarded([&] {
    for (long long k = k0; k < k1; ++k)
      pinocchio::aba(*L->plant_model, *L->plant_data,
                     VectorRef(VectorMap(QVT[0].data + k * nv, nv)),
                     VectorRef(VectorMap(QVT[1].data + k * nv, nv)),
                     VectorRef(VectorMap(QVT[2].data + k * nv, nv)), pinocchio::Convention::LOCAL);
  });
  for (auto& a : QVT) release(a);
  if (!ok) return nullptr;
  Py_RETURN_NONE;
}

// pinocchio_calls(loop, n): a tick's Pinocchio calls alone, n times (crba of the nominal
// model at rows 0 of B, four aba of the plant at rows 2, 3, 7), as the loop makes them:
// the yardstick of benchmarks/run.py's tick_over_pinocchio.
PyObject* pinocchio_calls(PyObject*, PyObject* const* args, Py_ssize_t nargs) {
  if (nargs != 2) {
    PyErr_SetString(PyExc_TypeError, "pinocchio_calls(loop, n)");
    return nullptr;
  }
  auto* L = static_cast<Loop*>(PyCapsule_GetPointer(args[0], "dobac_pin.native.Loop"));
  if (L == nullptr) return nullptr;
  const long long n = PyLong_AsLongLong(args[1]);
  if (PyErr_Occurred()) return nullptr;
  const bool ok = guarded([&] {
    for (long long i = 0; i < n; ++i) {
      pinocchio::crba(*L->model, *L->data, VectorRef(VectorMap(L->B.data, L->nv)),
                      pinocchio::Convention::LOCAL);
      for (int stage = 0; stage < 4; ++stage) acceleration(*L, L->a);
    }
  });
  if (!ok) return nullptr;
  Py_RETURN_NONE;
}

PyMethodDef methods[] = {
    {"pinocchio_calls",
     reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)(void)>(pinocchio_calls)),
     METH_FASTCALL, "pinocchio_calls(loop, n): crba + 4 aba, n times."},
    {"steps", reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)(void)>(steps)),
     METH_FASTCALL, "steps(loop, Q, V, k0, k1, kernel) -> -1 or the row whose step raised."},
    {"accelerations",
     reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)(void)>(accelerations)),
     METH_FASTCALL, "accelerations(loop, Q, V, TAU, k0, k1): pin.aba of the plant per row."},
    {"loop", make_loop, METH_VARARGS, "The fused tick's loop over one run's arrays."},
    {"run", reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)(void)>(run)), METH_FASTCALL,
     "run(loop, k0, k1, first, dt) -> -1, the stopping tick, or -2 - k (raised at k)."},
    {nullptr, nullptr, 0, nullptr}};

PyModuleDef module = {PyModuleDef_HEAD_INIT, "_native",
                      "The fused tick's loop in compiled code (dobac_pin.sim.native).", -1,
                      methods};

}  // namespace

PyMODINIT_FUNC PyInit__native(void) {
  PyObject* m = PyModule_Create(&module);
  if (m == nullptr) return nullptr;
  // What it was built against: dobac_pin.sim.native.status() refuses another Pinocchio or
  // Boost (Eigen, header-only, is reported).
  if (PyModule_AddStringConstant(m, "PINOCCHIO_VERSION", PINOCCHIO_VERSION) < 0 ||
      PyModule_AddIntConstant(m, "EIGEN_VERSION",
                              EIGEN_WORLD_VERSION * 10000 + EIGEN_MAJOR_VERSION * 100 +
                                  EIGEN_MINOR_VERSION) < 0 ||
      PyModule_AddIntConstant(m, "BOOST_VERSION", BOOST_VERSION) < 0) {
    Py_DECREF(m);
    return nullptr;
  }
  return m;
}
