// XLA FFI handler: one control step of a batch of humanoids in C MuJoCo (wfjax.envs.humanoid_physics).
//
// The same computation as MujocoPhysics._host_advance (the pure_callback path), without Python in
// the step: the input is (..., 2*nstate + nu) uint32 — each learner's float64 mjSTATE_INTEGRATION row
// as words, then its 17 PD targets as float32 bits — and the output (..., 2*nstate + K) uint32 — the
// new rows, then as float32 bits: raw floor contacts (nsub x nsens, 1 where the link's contact
// sensor found a contact), torso heights (nsub), torso velocities x, y (nsub x 2), final qpos, final
// qvel and an ok flag (1: no MuJoCo warning, no error, finite). The mjBatch of each calling thread
// and batch size is scratch space (the state comes with every call), made on first use.
//
// The model comes as a key (attribute "model": a hash of its MJB bytes, registered by
// WfjaxMjRegister), not as its address, so that the compiled program is the same in every process
// and JAX's persistent compilation cache can serve it to the next run.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <memory>
#include <mutex>
#include <vector>

#include <mujoco/mjbatch.h>
#include <mujoco/mujoco.h>

#include "xla/ffi/api/ffi.h"

namespace ffi = xla::ffi;

namespace {

std::mutex registry_mutex;
std::map<int64_t, const mjModel*>& registry() {
  static auto* models = new std::map<int64_t, const mjModel*>();  // never destroyed: handlers may outlive exit
  return *models;
}

const mjModel* registered(int64_t key) {
  std::lock_guard<std::mutex> lock(registry_mutex);
  auto it = registry().find(key);
  return it == registry().end() ? nullptr : it->second;
}

struct Scratch {
  mjBatch* batch = nullptr;
  std::vector<mjtNum> qpos, qvel, sens;
  ~Scratch() {
    if (batch) mjb_deleteBatch(batch);
  }
};

Scratch* scratch_for(const mjModel* m, int nsim, int nthread, int nsub) {
  thread_local std::map<std::pair<const mjModel*, int>, std::unique_ptr<Scratch>> cache;
  auto& s = cache[{m, nsim}];
  if (!s) {
    auto fresh = std::make_unique<Scratch>();
    mjBatchConfig cfg;
    mjb_defaultConfig(&cfg);
    cfg.nthread = std::min(nthread, nsim);  // more threads than simulations would only wait
    char err[512] = "";
    fresh->batch = mjb_makeBatch(m, nsim, &cfg, err, sizeof(err));
    if (!fresh->batch) return nullptr;
    fresh->qpos.resize(static_cast<size_t>(nsim) * nsub * m->nq);
    fresh->qvel.resize(static_cast<size_t>(nsim) * nsub * m->nv);
    fresh->sens.resize(static_cast<size_t>(nsim) * nsub * m->nsensordata);
    s = std::move(fresh);
  }
  return s.get();
}

ffi::Error Advance(int64_t model_key, int64_t nsub, int64_t nthread, ffi::Buffer<ffi::U32> in,
                   ffi::ResultBuffer<ffi::U32> out) {
  const mjModel* m = registered(model_key);
  if (!m) return ffi::Error(ffi::ErrorCode::kFailedPrecondition, "wfjax_mj_advance: model key not registered");
  const int nq = m->nq, nv = m->nv, nu = m->nu, ns = m->nsensordata;
  const int nstate = mj_stateSize(m, mjSTATE_INTEGRATION);
  const int64_t win = 2 * nstate + nu;
  const int64_t wout = 2 * nstate + nsub * ns + nsub + 2 * nsub + nq + nv + 1;
  const int64_t nsim = static_cast<int64_t>(in.element_count()) / win;
  if (nsim * win != static_cast<int64_t>(in.element_count()) ||
      nsim * wout != static_cast<int64_t>(out->element_count())) {
    return ffi::Error(ffi::ErrorCode::kInvalidArgument, "wfjax_mj_advance: buffer sizes do not match the model");
  }
  Scratch* s = scratch_for(m, static_cast<int>(nsim), static_cast<int>(nthread), static_cast<int>(nsub));
  if (!s) return ffi::Error(ffi::ErrorCode::kInternal, "wfjax_mj_advance: mjb_makeBatch failed");
  mjBatch* b = s->batch;
  mjtNum* rows = mjb_state(b);
  int csize = 0;
  const int64_t coff = mjb_stateComponent(b, mjSTATE_CTRL, &csize) - rows;
  const uint32_t* src = in.typed_data();
  for (int64_t i = 0; i < nsim; ++i) {
    const uint32_t* r = src + i * win;
    std::memcpy(rows + i * nstate, r, sizeof(mjtNum) * nstate);
    const float* ctrl = reinterpret_cast<const float*>(r + 2 * nstate);
    for (int k = 0; k < nu; ++k) rows[i * nstate + coff + k] = ctrl[k];
  }
  mjWarningStat* warn = mjb_warning(b);
  for (int64_t i = 0; i < nsim * mjNWARNING; ++i) warn[i].number = 0;
  mjBatchRecord rec[3] = {{"qpos", 0, s->qpos.data()}, {"qvel", 0, s->qvel.data()}, {"sensordata", 0, s->sens.data()}};
  mjb_rollout(b, nullptr, 0, static_cast<int>(nsub), nullptr, mjSTATE_CTRL, rec, ns > 0 ? 3 : 2);  // no sensors: no record
  const int* status = mjb_status(b);
  uint32_t* dst = out->typed_data();
  for (int64_t i = 0; i < nsim; ++i) {
    uint32_t* o = dst + i * wout;
    std::memcpy(o, rows + i * nstate, sizeof(mjtNum) * nstate);
    float* f = reinterpret_cast<float*>(o + 2 * nstate);
    const mjtNum* qp = s->qpos.data() + i * nsub * nq;
    const mjtNum* qv = s->qvel.data() + i * nsub * nv;
    const mjtNum* se = s->sens.data() + i * nsub * ns;
    bool ok = status[i] == 0;
    for (int w = 0; w < mjNWARNING; ++w) ok = ok && warn[i * mjNWARNING + w].number == 0;
    for (int64_t k = 0; k < nsub * nq; ++k) ok = ok && std::isfinite(qp[k]);
    for (int64_t k = 0; k < nsub * nv; ++k) ok = ok && std::isfinite(qv[k]);
    for (int64_t k = 0; k < nsub * ns; ++k) *f++ = se[k] > 0 ? 1.0f : 0.0f;
    for (int64_t t = 0; t < nsub; ++t) *f++ = static_cast<float>(qp[t * nq + 2]);
    for (int64_t t = 0; t < nsub; ++t) {
      *f++ = static_cast<float>(qv[t * nv + 0]);
      *f++ = static_cast<float>(qv[t * nv + 1]);
    }
    for (int k = 0; k < nq; ++k) *f++ = static_cast<float>(qp[(nsub - 1) * nq + k]);
    for (int k = 0; k < nv; ++k) *f++ = static_cast<float>(qv[(nsub - 1) * nv + k]);
    *f++ = ok ? 1.0f : 0.0f;
  }
  return ffi::Error::Success();
}

}  // namespace

// Registers the model of ``key`` (the caller keeps it alive); returns 0, or 1 where the key already
// names another model.
extern "C" int WfjaxMjRegister(int64_t key, const mjModel* m) {
  std::lock_guard<std::mutex> lock(registry_mutex);
  auto [it, fresh] = registry().emplace(key, m);
  return fresh || it->second == m ? 0 : 1;
}

XLA_FFI_DEFINE_HANDLER_SYMBOL(WfjaxMjAdvance, Advance,
                              ffi::Ffi::Bind()
                                  .Attr<int64_t>("model")
                                  .Attr<int64_t>("nsub")
                                  .Attr<int64_t>("nthread")
                                  .Arg<ffi::Buffer<ffi::U32>>()
                                  .Ret<ffi::Buffer<ffi::U32>>());
