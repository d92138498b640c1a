#include "Metrics.h"
#include "RenderService.h"
#include "RenderWorker.h"

#include <marion/balancer/LeastQueueDispatcher.h>

#include <algorithm>

namespace marion::server {

RenderService::RenderService(RenderServiceConfig config, std::shared_ptr<const CellData> cell,
                             Metrics& metrics)
    : mConfig(std::move(config))
    , mMetrics(metrics)
    , mDispatcher(std::make_unique<balancer::LeastQueueDispatcher>(
          std::max<std::size_t>(1, mConfig.devices.size()))) {
    for (std::size_t i = 0; i < mConfig.devices.size(); ++i) {
        mWorkers.push_back(std::make_unique<RenderWorker>(
            static_cast<int>(i), mConfig.devices[i], mConfig, cell, mMetrics,
            [this](int worker) { mDispatcher->complete(static_cast<std::size_t>(worker)); }));
    }
}

RenderService::~RenderService() {
    stop();
}

SubmitResult RenderService::submit(const std::shared_ptr<RenderMailbox>& mailbox, RenderJob job) {
    const std::uint64_t id = job.message.id;
    if (draining()) {
        return {false, std::nullopt,
                ProtocolError{id, ErrorCode::ShuttingDown,
                              "the server is shutting down and takes no more renders"}};
    }
    if (!ready()) {
        return {false, std::nullopt,
                ProtocolError{id, ErrorCode::NotReady,
                              "the render workers are still starting; try again when "
                              "/readyz answers 200"}};
    }
    // Workers that failed to start take no work while another can.
    for (std::size_t i = 0; i < mWorkers.size(); ++i) {
        if (mWorkers[i]->failed()) {
            mDispatcher->exclude(i);
        }
    }
    const std::lock_guard lock(mailbox->mMutex);
    if (mailbox->mWaiting) {
        const std::uint64_t replaced = mailbox->mWaiting->message.id;
        mailbox->mWaiting = std::move(job);
        mMetrics.dropped.fetch_add(1);
        return {true, replaced, std::nullopt};
    }
    const std::optional<std::size_t> worker = mDispatcher->assignBelow(mConfig.maxLoadPerWorker);
    if (!worker) {
        return {false, std::nullopt,
                ProtocolError{id, ErrorCode::Overloaded,
                              "every worker has " + std::to_string(mConfig.maxLoadPerWorker) +
                                  " renders queued; try again later"}};
    }
    mailbox->mWaiting = std::move(job);
    mailbox->mQueued = true;
    mWorkers[*worker]->push(mailbox);
    return {true, std::nullopt, std::nullopt};
}

bool RenderService::ready() const {
    // Ready when every worker has started, and at least one of them could.
    bool any = false;
    for (const auto& worker : mWorkers) {
        if (!worker->ready() && !worker->failed()) {
            return false;
        }
        any = any || worker->ready();
    }
    return any;
}

bool RenderService::failed() const {
    return !mWorkers.empty() &&
           std::all_of(mWorkers.begin(), mWorkers.end(), [](const auto& w) { return w->failed(); });
}

bool RenderService::idle() const {
    for (std::size_t i = 0; i < mWorkers.size(); ++i) {
        if (mDispatcher->load(i) != 0) {
            return false;
        }
    }
    return true;
}

void RenderService::drain() {
    const std::lock_guard lock(mMutex);
    mDraining = true;
}

bool RenderService::draining() const {
    const std::lock_guard lock(mMutex);
    return mDraining;
}

void RenderService::stop() {
    {
        const std::lock_guard lock(mMutex);
        mDraining = true;
        if (mStopped) {
            return;
        }
        mStopped = true;
    }
    for (const auto& worker : mWorkers) {
        worker->stop();
    }
}

void RenderService::reload(std::shared_ptr<const CellData> cell) {
    for (const auto& worker : mWorkers) {
        worker->reload(cell);
    }
}

std::vector<WorkerStatus> RenderService::status() const {
    std::vector<WorkerStatus> result;
    for (std::size_t i = 0; i < mWorkers.size(); ++i) {
        WorkerStatus status = mWorkers[i]->status();
        status.load = mDispatcher->load(i);
        result.push_back(std::move(status));
    }
    return result;
}

} // namespace marion::server
