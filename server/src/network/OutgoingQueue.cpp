#include "OutgoingQueue.h"

#include <algorithm>

namespace marion::server {

bool OutgoingQueue::push(Message message) {
    if (mBytes + message.size() > mMaxBytes) {
        return false;
    }
    mBytes += message.size();
    mMessages.push_back(std::move(message));
    return true;
}

OutgoingQueue::TourPush OutgoingQueue::pushTourFrame(std::string header, SharedJpeg jpeg,
                                                     std::size_t inFlight) {
    for (std::size_t i = inFlight; i + 1 < mMessages.size(); ++i) {
        if (!mMessages[i].tourFrame) {
            continue;
        }
        Message& text = mMessages[i];
        Message& image = mMessages[i + 1];
        const std::size_t rest = mBytes - text.size() - image.size();
        if (rest + header.size() + jpeg->size() > mMaxBytes) {
            return TourPush::OverBudget;
        }
        text.text = std::move(header);
        image.bytes = std::move(jpeg);
        mBytes = rest + text.size() + image.size();
        return TourPush::Replaced;
    }
    Message text{false, std::move(header), {}, true};
    Message image{true, {}, std::move(jpeg), false};
    if (mBytes + text.size() + image.size() > mMaxBytes) {
        return TourPush::OverBudget;
    }
    mBytes += text.size() + image.size();
    mMessages.push_back(std::move(text));
    mMessages.push_back(std::move(image));
    return TourPush::Queued;
}

bool OutgoingQueue::hasUnsentTourFrame(std::size_t inFlight) const {
    for (std::size_t i = inFlight; i + 1 < mMessages.size(); ++i) {
        if (mMessages[i].tourFrame) {
            return true;
        }
    }
    return false;
}

void OutgoingQueue::pop() {
    mBytes -= mMessages.front().size();
    mMessages.pop_front();
}

bool RenderRateLimit::take(Clock::time_point now) {
    const double elapsed = std::max(0.0, std::chrono::duration<double>(now - mTime).count());
    mTokens = std::min(mRate, mTokens + elapsed * mRate);
    mTime = now;
    if (mTokens < 1.0) {
        return false;
    }
    mTokens -= 1.0;
    return true;
}

} // namespace marion::server
