"""
sensor_msgs/Image and CompressedImage <-> gray or BGR arrays.

With the size limits every camera image must meet. See docs/ros_interface.md, "Camera input".
"""
import cv2
import numpy as np

from ..errors import MessageError

IMAGE_ENCODINGS = {
    'mono8': (1, np.uint8, None),
    'mono16': (1, np.uint16, None),
    'bgr8': (3, np.uint8, None),
    'rgb8': (3, np.uint8, cv2.COLOR_RGB2BGR),
    'bgra8': (4, np.uint8, cv2.COLOR_BGRA2BGR),
    'rgba8': (4, np.uint8, cv2.COLOR_RGBA2BGR),
}
COMPRESSED_FORMATS = ('jpeg', 'jpg', 'png')
MIN_IMAGE_SIDE = 30  # one SYBA feature region
MAX_IMAGE_SIDE = 16384  # px a side: beyond this no camera
MAX_IMAGE_PIXELS = 7680 * 4320  # 8K UHD: a field claiming more would cost a depth map's memory


def image_to_array(msg) -> np.ndarray:
    """sensor_msgs/Image -> gray (H, W) uint8/uint16 or BGR (H, W, 3) uint8 array."""
    encoding = str(msg.encoding).lower()
    if encoding not in IMAGE_ENCODINGS:
        raise MessageError(f'unsupported encoding {msg.encoding!r} (supported: '
                           f'{", ".join(IMAGE_ENCODINGS)})')
    channels, dtype, code = IMAGE_ENCODINGS[encoding]
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    check_image_size(width, height)
    row_bytes = width * channels * np.dtype(dtype).itemsize
    if step < row_bytes:
        raise MessageError(f'step {step} is smaller than width x pixel size = {row_bytes}')
    data = msg.data
    size = len(data)
    if size != height * step:
        raise MessageError(f'data holds {size} bytes, expected height x step = {height * step}')
    buffer = np.frombuffer(data if isinstance(data, (bytes, bytearray, memoryview)) else
                           memoryview(data), np.uint8)
    rows = buffer.reshape(height, step)[:, :row_bytes]
    pixels = rows.view(np.dtype(dtype).newbyteorder('>' if msg.is_bigendian else '<'))
    pixels = pixels.astype(dtype, copy=False).reshape(height, width, channels)
    if channels == 1:
        return np.ascontiguousarray(pixels[:, :, 0])
    return cv2.cvtColor(pixels, code) if code is not None else np.ascontiguousarray(pixels)


def compressed_to_array(msg) -> np.ndarray:
    """sensor_msgs/CompressedImage (JPEG or PNG) -> gray or BGR array."""
    fmt = str(msg.format).lower()  # 'jpeg', 'png', 'bgr8; jpeg compressed bgr8', ...
    if 'compresseddepth' in fmt or not any(name in fmt for name in COMPRESSED_FORMATS):
        raise MessageError(f'unsupported compressed format {msg.format!r} (jpeg or png)')
    buffer = np.frombuffer(bytes(msg.data), np.uint8)
    if buffer.size == 0:
        raise MessageError('compressed image has no data')
    image = cv2.imdecode(buffer, cv2.IMREAD_UNCHANGED)
    if image is None:
        raise MessageError(f'compressed image ({buffer.size} bytes, {msg.format!r}) does not '
                           f'decode')
    if image.ndim == 3 and image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    check_image_size(image.shape[1], image.shape[0])
    return image


def check_image_size(width, height):
    """
    Check that a camera image holds a feature region and is no larger than a field may claim.

    MessageError otherwise (the ego-motion and monitor nodes would refuse the fields of a
    larger one).
    """
    if height < MIN_IMAGE_SIDE or width < MIN_IMAGE_SIDE:
        raise MessageError(f'image {width}x{height} is smaller than the {MIN_IMAGE_SIDE}x'
                           f'{MIN_IMAGE_SIDE} feature region')
    if height > MAX_IMAGE_SIDE or width > MAX_IMAGE_SIDE:
        raise MessageError(f'image {width}x{height} is larger than {MAX_IMAGE_SIDE} px a side')
    if height * width > MAX_IMAGE_PIXELS:
        raise MessageError(f'image {width}x{height} has more than {MAX_IMAGE_PIXELS} pixels '
                           f'(8K UHD)')


def array_to_image(array: np.ndarray, header=None):
    """
    Return the sensor_msgs/Image of an array.

    Gray uint8 as mono8, gray uint16 as mono16, BGR uint8 as bgr8, float32 as 32FC1.
    """
    from sensor_msgs.msg import Image

    array = np.ascontiguousarray(array)
    if array.ndim == 2 and array.dtype == np.uint8:
        encoding, channels = 'mono8', 1
    elif array.ndim == 2 and array.dtype == np.uint16:
        encoding, channels = 'mono16', 1
    elif array.ndim == 3 and array.shape[2] == 3 and array.dtype == np.uint8:
        encoding, channels = 'bgr8', 3
    elif array.ndim == 2 and array.dtype == np.float32:
        encoding, channels = '32FC1', 1
    else:
        raise MessageError(f'cannot encode a {array.dtype} array of shape {array.shape}')
    msg = Image()
    if header is not None:
        msg.header = header
    msg.height, msg.width = array.shape[:2]
    msg.encoding = encoding
    msg.is_bigendian = False
    msg.step = array.shape[1] * channels * array.dtype.itemsize
    msg.data = array.tobytes()  # bytes, never an ndarray: 100x faster to assign
    return msg


def array_to_compressed(array: np.ndarray, header=None, fmt='jpeg', quality=90):
    """Gray or BGR array -> sensor_msgs/CompressedImage (jpeg or png)."""
    from sensor_msgs.msg import CompressedImage

    ext, params = ('.png', []) if fmt == 'png' else ('.jpg', [cv2.IMWRITE_JPEG_QUALITY, quality])
    ok, encoded = cv2.imencode(ext, array, params)
    if not ok:
        raise MessageError(f'cannot encode a {array.dtype} array of shape {array.shape} as {fmt}')
    msg = CompressedImage()
    if header is not None:
        msg.header = header
    msg.format = 'png' if fmt == 'png' else 'jpeg'
    msg.data = encoded.tobytes()
    return msg
